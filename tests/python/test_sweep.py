"""fbknee.sweep and fbknee.run_sweep_cases: a small gait-1 sweep (crossed and revolute at
2.0 and 2.4 km/h), locally with 1 and 2 threads and on a two-process Dask cluster, whose
rows must all be identical (parameters bitwise); and the typed errors of bad input."""

import numpy as np
import pytest

import fbknee

KNEES = ("crossed", "revolute")
SPEEDS = (2.0, 2.4)


def small(**kw):
    return fbknee.sweep(gaits=(1,), knees=KNEES, speeds_kmh=SPEEDS, **kw)


@pytest.fixture(scope="module")
def local():
    return small(jobs=2)


def assert_same_rows(a, b):
    assert len(a) == len(b)
    for ra, rb in zip(a, b):
        assert ra.keys() == rb.keys()
        for k in ra:
            if k == "params":
                assert ra[k].dtype == rb[k].dtype == np.float64
                assert ra[k].tobytes() == rb[k].tobytes(), (ra["knee"], ra["speed_kmh"])
            elif isinstance(ra[k], float) and np.isnan(ra[k]):
                assert np.isnan(rb[k])
            else:
                assert ra[k] == rb[k], k


def test_rows_are_sorted_and_converged(local):
    keys = [(r["gait"], r["knee"], r["speed_kmh"]) for r in local]
    assert keys == [(1, k, v) for k in KNEES for v in SPEEDS]
    for r in local:
        assert r["status"] == "converged" and r["success"] and r["feasible"], r
        assert r["criterion"] > 0 and r["error"] is None
        assert r["params"].shape == (16,) and r["params"].flags.c_contiguous
    # The second speed of each series starts from the first's optimum.
    assert [r["warm"] for r in local] == [False, True, False, True]


def test_rows_do_not_depend_on_jobs(local):
    assert_same_rows(small(jobs=1), local)


def test_native_call_gives_the_same_rows(local):
    rows = fbknee.run_sweep_cases([1], list(KNEES), list(SPEEDS), jobs=1)
    assert_same_rows(rows, local)


def test_at_rest_first_reaches_the_gait2_cases():
    # cut short (one iteration), gait 2 with and without the at-rest first stage differs,
    # and each row is the matching `optimize` call's (one start: a sweep's default for
    # gait 2 is four, `optimize`'s one)
    rows = {}
    for flag in (True, False):
        (row,) = fbknee.sweep(
            gaits=(2,), knees=("crossed",), speeds_kmh=(2.2,), max_iterations=1,
            at_rest_first=flag, starts=1,
        )
        r = fbknee.optimize(
            gait=2, knee="crossed", speed_kmh=2.2, max_iterations=1, at_rest_first=flag
        )
        assert row["criterion"] == r.criterion and row["params"].tobytes() == r.params.tobytes()
        rows[flag] = row
    assert rows[True]["criterion"] != rows[False]["criterion"]


def test_as_array(local):
    a = fbknee.sweep_to_array(local)
    assert a.dtype.names[:4] == ("gait", "knee", "speed_kmh", "status")
    assert "params" not in a.dtype.names
    assert a.dtype["knee"] == np.dtype("U8") and a.dtype["status"] == np.dtype("U20")
    assert list(a["knee"]) == [r["knee"] for r in local]
    np.testing.assert_array_equal(a["criterion"], [r["criterion"] for r in local])


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("dask.distributed")
    cluster = distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=40,
    )
    c = distributed.Client(cluster)
    try:
        yield c
    finally:
        c.close()
        cluster.close()


def test_dask_gives_the_local_rows(local, client):
    assert_same_rows(small(client=client), local)


def test_dask_sends_the_model(client):
    model = fbknee.Model.default()
    rows = fbknee.sweep(
        knees=("revolute",), speeds_kmh=[2.0], model=model, client=client
    )
    local_rows = fbknee.sweep(knees=("revolute",), speeds_kmh=[2.0], model=model)
    assert_same_rows(rows, local_rows)


@pytest.mark.parametrize("use_client", [False, True])
def test_bad_input_raises_typed_errors(request, use_client):
    kw = {"client": request.getfixturevalue("client")} if use_client else {}
    with pytest.raises(fbknee.UnknownOptionError):
        fbknee.sweep(knees=("bent",), speeds_kmh=[2.0], **kw)
    with pytest.raises(fbknee.UnknownOptionError):
        fbknee.sweep(gaits=(3,), speeds_kmh=[2.0], **kw)
    for bad in ([0.0], [-1.0], [float("nan")]):
        with pytest.raises(fbknee.InvalidParameterError):
            fbknee.sweep(speeds_kmh=bad, **kw)
    for field in ("gaits", "knees", "speeds_kmh"):
        with pytest.raises(fbknee.InvalidParameterError):
            fbknee.sweep(**{field: []}, **kw)
    with pytest.raises(fbknee.InvalidParameterError):
        fbknee.sweep(speeds_kmh=[2.0, 2.0], **kw)
    with pytest.raises(fbknee.InvalidParameterError):
        fbknee.sweep(speeds_kmh=[2.0], jobs=0)
