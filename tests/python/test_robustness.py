"""Bad input from Python: typed errors naming the culprit, never a crash; pickling.

Each case here was once a crash, a panic, a misleading error or silently accepted input
(an adversarial review, 2026-12-18)."""

import copy
import pickle

import numpy as np
import pytest

import fbknee


# --- Model.from_dict ---------------------------------------------------------------------


def test_from_dict_refuses_a_dict_that_contains_itself():
    d = {}
    d["foot"] = d
    with pytest.raises(fbknee.InvalidParameterError, match="deeper than 32") as e:
        fbknee.Model.from_dict(d)
    assert e.value.field.startswith("foot.foot")


def test_from_dict_refuses_a_list_that_contains_itself_and_deep_nesting():
    loop = []
    loop.append(loop)
    with pytest.raises(fbknee.InvalidParameterError, match="deeper"):
        fbknee.Model.from_dict({"gravity": loop})
    deep = {}
    node = deep
    for _ in range(100_000):
        node["x"] = {}
        node = node["x"]
    with pytest.raises(fbknee.InvalidParameterError, match="deeper"):
        fbknee.Model.from_dict(deep)


def test_from_dict_reads_numpy_scalars_as_numbers():
    m = fbknee.Model.default()
    d = m.to_dict()
    d["gravity"] = np.float64(d["gravity"])
    d["shin"]["mass"] = np.float32(d["shin"]["mass"])
    d["run"]["samples_single_support"] = np.int64(d["run"]["samples_single_support"])
    m2 = fbknee.Model.from_dict(d)
    assert m2.to_dict()["shin"]["mass"] == float(np.float32(m.to_dict()["shin"]["mass"]))
    assert m2.to_dict()["run"]["samples_single_support"] == 32


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda d: d.__setitem__("gravity", object()), "gravity"),
        (lambda d: d["shin"].__setitem__("mass", float("nan")), "shin.mass"),
        (lambda d: d["run"].__setitem__("samples_single_support", 2**70), "run.samples_single_support"),
        (lambda d: d.__setitem__(7, 1.0), "(the dict)"),
    ],
    ids=["object", "nan", "huge-int", "int-key"],
)
def test_from_dict_names_the_bad_field(edit, field):
    d = fbknee.Model.default().to_dict()
    edit(d)
    with pytest.raises(fbknee.InvalidParameterError) as e:
        fbknee.Model.from_dict(d)
    assert e.value.field == field


def test_huge_sample_counts_are_refused_not_allocated():
    d = fbknee.Model.default().to_dict()
    d["run"]["samples_single_support"] = 2**40
    with pytest.raises(fbknee.InvalidParameterError, match="at most 1024"):
        fbknee.Model.from_dict(d)
    # 1024: every evaluation also checks a grid 4 times finer, within the gait's 4096
    for n in (2**40, 2**62, 1028):
        with pytest.raises(fbknee.InvalidParameterError, match="at most 1024"):
            fbknee.Gait(1, samples=n)
    assert fbknee.Gait(1, samples=1024).samples == 1024


# --- speeds --------------------------------------------------------------------------------


@pytest.mark.parametrize("kmh", [1e6, 200.0, 1e-300, 1e-4])
def test_gait_refuses_speeds_no_step_can_have(kmh):
    with pytest.raises(fbknee.InvalidParameterError) as e:
        fbknee.Gait(1, speed_kmh=kmh)
    assert e.value.field == "speed"


def test_a_speed_the_start_heuristic_cannot_serve_names_the_speed():
    g = fbknee.Gait(1, speed_kmh=100.0)
    with pytest.raises(fbknee.InvalidParameterError, match="no built-in starting point") as e:
        g.initial_guess()
    assert e.value.field == "speed"
    with pytest.raises(fbknee.InvalidParameterError, match="pass a start"):
        fbknee.optimize(gait=1, speed_kmh=100.0, max_iterations=1)


def test_reprs_print_tiny_numbers_in_exponent_form():
    r = repr(fbknee.Gait(1, speed_kmh=0.01))
    assert "speed_kmh=0.01" in r
    with pytest.raises(fbknee.InvalidParameterError) as e:
        fbknee.Gait(1, speed_kmh=1e-300)
    assert len(str(e.value)) < 300 and "e-" in str(e.value)


# --- arrays and derivatives ------------------------------------------------------------------


def test_dimension_errors_always_carry_expected_and_got():
    b = fbknee.Biped.default()
    for bad in ([0.0] * 13, np.zeros(13, np.float32)):
        with pytest.raises(fbknee.DimensionError) as e:
            b.mass_matrix(bad)
        assert e.value.expected is None and e.value.got is None
    with pytest.raises(fbknee.DimensionError) as e:
        b.mass_matrix(np.zeros(12))
    assert (e.value.expected, e.value.got) == (13, 12)


def test_optimize_names_its_start_argument():
    with pytest.raises(fbknee.DimensionError, match="start") as e:
        fbknee.optimize(gait=1, start=np.zeros(3))
    assert e.value.what == "start"
    with pytest.raises(fbknee.NotFiniteError, match="start"):
        fbknee.optimize(gait=1, start=np.full(16, np.nan))


def test_derivatives_where_the_gait_is_undefined_raise_its_own_error():
    nlp = fbknee.GaitNlp(fbknee.Gait(1))
    _, hi = nlp.bounds()
    with pytest.raises(fbknee.OutOfReachError) as value_error:
        nlp.objective(hi)
    for call in (nlp.gradient, nlp.jacobian, nlp.derivatives):
        with pytest.raises(fbknee.OutOfReachError) as e:
            call(hi)
        assert e.value.what == value_error.value.what


# --- impacts ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "after, leaving", [(["flat1"], ["flat1"]), (["flat2"], ["flat1", "flat1"])]
)
def test_impact_refuses_contradictory_contacts(after, leaving):
    b = fbknee.Biped.default()
    x, xd, _ = b.complete_single_support(np.zeros(6), np.zeros(6), np.zeros(6))
    with pytest.raises(fbknee.InvalidParameterError, match="flat1") as e:
        b.impact(x, xd, after=after, leaving=leaving)
    assert e.value.field == "leaving"


# --- sweep inputs ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, error",
    [
        # a value of the wrong type is a TypeError (booleans are not numbers, issue 28)
        (dict(gaits=[1.5]), TypeError),
        (dict(gaits=[True]), TypeError),
        (dict(gaits=["1"]), TypeError),
        (dict(gaits=[3]), fbknee.UnknownOptionError),
        (dict(speeds_kmh=np.array([[2.2]])), fbknee.InvalidParameterError),
        (dict(knees=[3]), fbknee.UnknownOptionError),
        (dict(share_basins="no"), TypeError),
    ],
    ids=["float-gait", "bool-gait", "str-gait", "unknown-gait", "2-D-speeds", "int-knee",
         "str-flag"],
)
def test_sweep_refuses_what_it_would_have_coerced(kwargs, error):
    with pytest.raises(error):
        fbknee.sweep(**{"speeds_kmh": [2.2], **kwargs})


def test_sweep_takes_single_values_and_any_case():
    rows = fbknee.sweep(gaits=1, knees="Crossed", speeds_kmh=2.2, max_iterations=1)
    assert [(r["gait"], r["knee"], r["speed_kmh"]) for r in rows] == [(1, "crossed", 2.2)]


def test_sweep_checks_its_options_before_submitting_to_a_cluster():
    class NoClient:
        def submit(self, *a, **k):  # pragma: no cover - must not be reached
            raise AssertionError("submitted")

    for bad in (dict(starts=0), dict(max_iterations=0), dict(starts_gait2=-1)):
        with pytest.raises(fbknee.InvalidParameterError):
            fbknee.sweep(client=NoClient(), **bad)
    with pytest.raises(fbknee.InvalidParameterError, match="listed twice"):
        fbknee.sweep(client=NoClient(), knees=["crossed", "CROSSED"])


# --- pickling ----------------------------------------------------------------------------


def _objects():
    m = fbknee.Model.default(knee="open")
    g = fbknee.Gait(2, model=m, speed_kmh=2.3, samples=16)
    return [m, fbknee.FourBar.from_model(m), fbknee.Biped.from_model(m), g, fbknee.GaitNlp(g)]


@pytest.mark.parametrize("i", range(5), ids=["Model", "FourBar", "Biped", "Gait", "GaitNlp"])
def test_objects_pickle_and_copy_to_equal_objects(i):
    obj = _objects()[i]
    for twin in (pickle.loads(pickle.dumps(obj)), copy.copy(obj), copy.deepcopy(obj)):
        assert type(twin) is type(obj) and repr(twin) == repr(obj)


def test_a_pickled_gait_evaluates_bit_for_bit():
    g = fbknee.Gait(2, knee="revolute", speed_kmh=2.3)
    twin = pickle.loads(pickle.dumps(g))
    p = g.initial_guess()
    a, b = g.evaluate(p), twin.evaluate(p)
    assert a["criterion"] == b["criterion"]
    assert np.array_equal(a["constraints"], b["constraints"])
    assert twin.samples_ds == g.samples_ds and twin.model == g.model


def test_a_pickled_fourbar_keeps_its_branch_and_curve():
    fb = fbknee.FourBar("open", motor="thigh_c")
    twin = pickle.loads(pickle.dumps(fb))
    th = np.radians(np.linspace(0, 90, 7))
    for k, v in fb.curve(th).items():
        assert np.array_equal(v, twin.curve(th)[k], equal_nan=True), k


@pytest.mark.parametrize("segment, com", [("shin", 5.0), ("shin", -5.0), ("trunk", 100.0)])
def test_a_centre_of_mass_off_its_segment_is_refused(segment, com):
    d = fbknee.Model.default().to_dict()
    d[segment]["com"] = com
    with pytest.raises(fbknee.InvalidParameterError) as e:
        fbknee.Model.from_dict(d)
    assert e.value.field == f"{segment}.com"


def test_io_errors_are_oserrors_with_errno_strerror_and_filename(tmp_path):
    import errno

    missing = tmp_path / "nope.toml"
    with pytest.raises(fbknee.IoError) as e:
        fbknee.Model.from_file(missing)
    assert isinstance(e.value, OSError) and isinstance(e.value, fbknee.FbkneeError)
    assert e.value.errno == errno.ENOENT
    assert e.value.filename == str(missing) and e.value.path == str(missing)
    assert e.value.strerror and "os error" not in e.value.strerror
    with pytest.raises(fbknee.IoError) as e:
        fbknee.Model.default().to_file(tmp_path / "no-such-dir" / "m.toml")
    assert e.value.errno == errno.ENOENT


# --- Ctrl-C ----------------------------------------------------------------------------------


def test_ctrl_c_stops_an_optimisation_and_keeps_its_best_point():
    import os
    import signal
    import threading

    # SIGINT once the run is under way (gait 2 takes seconds and converges if left alone)
    timer = threading.Timer(0.6, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt) as e:
            fbknee.optimize(gait=2, knee="crossed", starts=2, at_rest_first=False, search=False)
    finally:
        timer.cancel()
    r = e.value.result
    assert r.status == "interrupted" and not r.success
    assert all(s["status"] == "interrupted" for s in r.starts)
    assert np.isfinite(r.params).all() and np.isfinite(r.criterion)
    assert 0 < r.iterations < 300
    # the package still works after it
    assert fbknee.optimize(gait=1, max_iterations=2).status == "max_iterations"


def test_ctrl_c_stops_a_sweep_and_keeps_its_finished_rows():
    import os
    import signal
    import threading

    speeds = [round(1.0 + 0.1 * i, 3) for i in range(30)]
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt) as e:
            fbknee.sweep(gaits=1, knees=["crossed", "revolute"], speeds_kmh=speeds)
    finally:
        timer.cancel()
    rows = e.value.rows
    assert len(rows) < 2 * len(speeds)
    assert all(r["status"] != "interrupted" for r in rows)
    # each kept row is the row an uninterrupted sweep gives (series are sequential from
    # their first speed, so a finished prefix is exactly reproducible)
    for r in rows[:2]:
        again = fbknee.sweep(gaits=1, knees=r["knee"], speeds_kmh=speeds[: speeds.index(r["speed_kmh"]) + 1])
        assert np.array_equal(again[-1]["params"], r["params"])
