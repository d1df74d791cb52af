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
    # gait 2 is four, `optimize` is told one; `optimize` alone: a sweep's own runs are
    # not the search unless asked)
    rows = {}
    for flag in (True, False):
        (row,) = fbknee.sweep(
            gaits=(2,), knees=("crossed",), speeds_kmh=(2.2,), max_iterations=1,
            at_rest_first=flag, starts=1,
        )
        r = fbknee.optimize(
            gait=2, knee="crossed", speed_kmh=2.2, max_iterations=1, at_rest_first=flag,
            search=False, starts=1,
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


# ------------------------------------------------------------------ the sharing pass

def open_and_revolute(**kw):
    return fbknee.sweep(gaits=1, knees=("open", "revolute"), speeds_kmh=[1.5], jobs=2, **kw)


@pytest.fixture(scope="module")
def shared():
    return open_and_revolute()


def test_the_pass_reaches_the_open_knees_lower_basin(shared):
    # docs/SEARCH.md: gait 1's open knee at 1.5 km/h, 25.34 from its own start, 23.69
    # from the revolute knee's optimum
    own = open_and_revolute(share_basins=False)
    assert [r["origin"] for r in own] == ["own", "own"]
    assert [r["round"] for r in own] == [0, 0]
    open_row, revolute_row = shared
    assert open_row["origin"] == "from revolute 1.5 km/h" and open_row["round"] == 1
    assert open_row["feasible"]
    assert open_row["criterion"] < own[0]["criterion"] - 1.0
    assert_same_rows([revolute_row], own[1:])
    a = fbknee.sweep_to_array(shared)
    assert list(a["origin"]) == ["from revolute 1.5 km/h", "own"]
    assert list(a["round"]) == [1, 0]


def test_a_journal_with_the_pass_resumes_to_the_same_rows(shared, tmp_path):
    import json

    rows = open_and_revolute(journal=tmp_path)
    assert_same_rows(rows, shared)
    journal = tmp_path / "results.jsonl"
    lines = journal.read_text().splitlines()
    # each case's own run, then the improvement as a further line
    assert [json.loads(line)["round"] for line in lines] == [0, 0, 1]
    assert_same_rows(open_and_revolute(journal=tmp_path, resume=True), shared)
    # a journal written before the pass (rows without origin and round): the pass runs
    # on resume and ends with the same rows
    old = []
    for line in lines[:2]:
        row = json.loads(line)
        del row["origin"], row["round"]
        old.append(json.dumps(row))
    journal.write_text("\n".join(old) + "\n")
    assert_same_rows(open_and_revolute(journal=tmp_path, resume=True), shared)
    assert len(journal.read_text().splitlines()) == 3


def test_dask_runs_the_pass_on_the_series_rows(shared, client):
    rows = fbknee.sweep(
        gaits=1, knees=("open", "revolute"), speeds_kmh=[1.5], client=client, jobs=2
    )
    assert_same_rows(rows, shared)
