"""fbknee.Gait: construction and its options, the built-in start of every gait and knee,
the record's arrays, cyclicity through the last impact, Newton's law and the inverse
dynamics on the record, JSON and constraint names, and bad parameters."""

import ast
import inspect
import json

import numpy as np
import pytest

import fbknee
from test_stubs import real_params, stub_classes, stub_params

GAITS = [1, 2]
KNEES = ["crossed", "open", "revolute"]


@pytest.fixture(scope="module")
def evaluations():
    """{(gait, knee): (Gait, Biped, evaluation of the built-in start)}."""
    out = {}
    for gait in GAITS:
        for knee in KNEES:
            g = fbknee.Gait(gait, knee=knee)
            out[gait, knee] = (g, fbknee.Biped.from_model(g.model), g.evaluate(g.initial_guess()))
    return out


def relabel_permutation(names):
    """Indices that swap legs 1 and 2 (SPEC §4): coordinate i takes coordinate perm[i]."""
    index = {n: i for i, n in enumerate(names)}
    swap = str.maketrans("12", "21")
    return np.array([index[n.translate(swap)] if n[-1] in "12" else index[n] for n in names])


# --- construction ----------------------------------------------------------------------


def test_defaults_follow_the_model():
    g = fbknee.Gait(1)
    assert (g.gait, g.knee, g.samples, g.samples_ds) == (1, "crossed", 32, 8)
    assert g.speed_kmh == pytest.approx(2.2)
    assert g.n_params == 16 == len(g.parameter_names)
    assert g.parameter_names[:3] == ["x_h(T)", "y_h(T)", "d"]
    assert g.model == fbknee.Model.default()
    assert "gait=1" in repr(g)
    g2 = fbknee.Gait(2, knee="revolute", speed_kmh=3.0, samples=16)
    assert (g2.gait, g2.knee, g2.n_params, g2.samples, g2.samples_ds) == (2, "revolute", 30, 16, 4)
    assert g2.speed_kmh == pytest.approx(3.0)
    assert g2.model.knee_kind == "revolute"


def test_model_and_knee_override():
    m = fbknee.Model.from_dict({**fbknee.Model.default("open").to_dict(), "run": {
        **fbknee.Model.default().to_dict()["run"], "speed_kmh": 1.8}})
    g = fbknee.Gait(1, model=m)
    assert g.knee == "open" and g.speed_kmh == pytest.approx(1.8)
    assert fbknee.Gait(1, model=m, knee="crossed").knee == "crossed"
    assert fbknee.Gait(1, model=m, speed_kmh=2.5).speed_kmh == pytest.approx(2.5)


@pytest.mark.parametrize(
    "kwargs, error, attr",
    [
        (dict(gait=3), fbknee.UnknownOptionError, ("what", "gait")),
        (dict(gait=0), fbknee.UnknownOptionError, ("what", "gait")),
        (dict(gait=1, knee="bent"), fbknee.UnknownOptionError, ("value", "bent")),
        (dict(gait=1, speed_kmh=0.0), fbknee.InvalidParameterError, ("field", "speed_kmh")),
        (dict(gait=1, speed_kmh=float("nan")), fbknee.InvalidParameterError, ("field", "speed_kmh")),
        (dict(gait=1, samples=6), fbknee.InvalidParameterError, ("field", "samples")),
        (dict(gait=1, samples=0), fbknee.InvalidParameterError, ("field", "samples")),
        (dict(gait=1, samples=-4), fbknee.InvalidParameterError, ("field", "samples")),
    ],
)
def test_bad_options_raise_typed_errors(kwargs, error, attr):
    with pytest.raises(error) as info:
        fbknee.Gait(**kwargs)
    assert isinstance(info.value, ValueError)
    assert getattr(info.value, attr[0]) == attr[1]


# --- the built-in start of every gait and knee -----------------------------------------


def test_paper_params():
    g1 = fbknee.Gait(1)
    p1 = g1.paper_params()
    assert p1.shape == (16,) and p1.dtype == np.float64
    assert p1[:3].tolist() == [0.1221, 0.7938, 0.2485]
    assert g1.evaluate(p1)["criterion"] == pytest.approx(3618.2, abs=0.1)
    g2 = fbknee.Gait(2)
    p2 = g2.paper_params()
    assert p2.shape == (30,)
    names = g2.parameter_names
    assert p2[names.index("T_DS")] == 0.1306
    assert p2[names.index("q_trunk(T)")] == -0.1824
    assert np.isfinite(g2.evaluate(p2)["criterion"])
    # The published gait-1 hip is beyond the revolute leg's reach.
    with pytest.raises(fbknee.OutOfReachError):
        fbknee.Gait(1, knee="revolute").evaluate(fbknee.Gait(1, knee="revolute").paper_params())


@pytest.mark.parametrize("gait", GAITS)
@pytest.mark.parametrize("knee", KNEES)
def test_initial_guess_evaluates(evaluations, gait, knee):
    g, b, e = evaluations[gait, knee]
    p = g.initial_guess()
    assert p.shape == (g.n_params,) and p.dtype == np.float64 and np.isfinite(p).all()
    assert np.isfinite(e["criterion"]) and e["criterion"] > 0
    assert e["constraints"].shape == (g.n_constraints,)
    assert e["max_violation"] == pytest.approx(e["constraints"].max())
    assert e["feasible"] == (e["max_violation"] <= 1e-6)
    assert (e["gait"], e["knee"]) == (gait, knee)
    assert e["speed_kmh"] == pytest.approx(2.2)
    np.testing.assert_array_equal(e["params"], p)
    assert e["param_names"] == g.parameter_names
    assert e["criterion"] == pytest.approx(e["criterion_ds"] + e["criterion_ss"])
    assert e["duration"] == pytest.approx(e["duration_ds"] + e["duration_ss"])
    assert e["duration"] == pytest.approx(e["step_length"] / (2.2 / 3.6))
    names = [i["name"] for i in e["impacts"]]
    assert names == (["flat"] if gait == 1 else ["toe", "heel"])
    if gait == 1:
        assert e["duration_ds"] == 0.0 and e["criterion_ds"] == 0.0


@pytest.mark.parametrize("gait", GAITS)
@pytest.mark.parametrize("knee", KNEES)
def test_record_shapes_and_dtypes(evaluations, gait, knee):
    g, b, e = evaluations[gait, knee]
    n_ss, n_ds = g.samples + 1, (g.samples_ds + 1 if gait == 2 else 0)
    N = n_ss + n_ds
    assert e["phase"] == ["ds"] * n_ds + ["ss"] * n_ss
    shapes = {
        "t": (N,), "x": (N, b.n), "xd": (N, b.n), "xdd": (N, b.n), "torques": (N, 6),
        "joint_speeds": (N, 6), "ground_force": (N, 2), "zmp_x": (N,), "com": (N, 2),
        "hip": (N, 2), "kinetic": (N,), "potential": (N,), "params": (g.n_params,),
        "constraints": (g.n_constraints,),
    }
    for key, shape in shapes.items():
        a = e[key]
        assert isinstance(a, np.ndarray) and a.dtype == np.float64, key
        assert a.shape == shape and a.flags.c_contiguous and a.flags.writeable, key
    assert np.all(np.diff(e["t"]) >= 0) and e["t"][0] == 0.0
    assert e["t"][-1] == pytest.approx(e["duration"])
    ss = np.array(e["phase"]) == "ss"
    assert np.isfinite(e["zmp_x"][ss]).all() and np.isnan(e["zmp_x"][~ss]).all()
    assert [len(r) for r in e["reaction"]] == [4] * n_ds + [3] * n_ss
    for key in ("x", "xd", "xdd", "torques", "joint_speeds", "com", "hip", "kinetic", "potential"):
        assert np.isfinite(e[key]).all(), key
    hx, hy = b.coordinates.index("x_hip"), b.coordinates.index("y_hip")
    np.testing.assert_allclose(e["hip"], e["x"][:, [hx, hy]], atol=1e-15)
    k = N // 2
    np.testing.assert_allclose(e["com"][k], b.com(e["x"][k]), atol=1e-12)
    assert e["kinetic"][k] == pytest.approx(b.kinetic_energy(e["x"][k], e["xd"][k]), rel=1e-12)
    assert e["potential"][k] == pytest.approx(b.potential_energy(e["x"][k]), rel=1e-12)
    for imp in e["impacts"]:
        assert imp["x"].shape == imp["xd_minus"].shape == imp["xd_plus"].shape == (b.n,)
        assert set(imp["validity"]) == {
            "normal_impulse_positive", "friction_cone", "cop_inside_foot", "leaving_upwards"}


# --- physics on the record -------------------------------------------------------------


@pytest.mark.parametrize("gait", GAITS)
@pytest.mark.parametrize("knee", KNEES)
def test_cyclicity_through_the_last_impact(evaluations, gait, knee):
    """The step starts from the relabelled post-impact state of the step's last impact:
    legs swapped, x_hip shifted by -step_length (SPEC §4, §9)."""
    g, b, e = evaluations[gait, knee]
    perm = relabel_permutation(b.coordinates)
    hx = b.coordinates.index("x_hip")
    last = e["impacts"][-1]
    assert last["t"] == pytest.approx(e["duration"])
    # The impact happens at the last sample's configuration and velocity.
    np.testing.assert_allclose(last["x"], e["x"][-1], atol=1e-10)
    np.testing.assert_allclose(last["xd_minus"], e["xd"][-1], atol=1e-10)
    x0 = e["x"][-1][perm]
    x0[hx] -= e["step_length"]
    np.testing.assert_allclose(e["x"][0], x0, rtol=0, atol=1e-10)
    np.testing.assert_allclose(e["xd"][0], last["xd_plus"][perm], rtol=0, atol=1e-10)


@pytest.mark.parametrize("gait", GAITS)
@pytest.mark.parametrize("knee", KNEES)
def test_newtons_law_on_every_sample(evaluations, gait, knee):
    """m a_com = sum of ground forces + m g on every sample, with a_com = J xdd + Jdot xd
    from Biped.com_velocity (J linear in the velocity; Jdot xd by a central difference
    along xd)."""
    g, b, e = evaluations[gait, knee]
    m, gravity = b.total_mass, g.model.to_dict()["gravity"]
    h = 1e-6
    for k in range(len(e["t"])):
        x, xd, xdd = e["x"][k], e["xd"][k], e["xdd"][k]
        jdot_xd = (b.com_velocity(x + h * xd, xd) - b.com_velocity(x - h * xd, xd)) / (2 * h)
        a = b.com_velocity(x, xdd) + jdot_xd
        force = e["ground_force"][k] + np.array([0.0, -m * gravity])
        np.testing.assert_allclose(m * a, force, rtol=0, atol=1e-6 * m * gravity)
        r = e["reaction"][k]
        total = r[:2] if len(r) == 3 else r[:2] + r[2:]
        np.testing.assert_array_equal(e["ground_force"][k], total)


@pytest.mark.parametrize("gait", GAITS)
@pytest.mark.parametrize("knee", KNEES)
def test_single_support_torques_match_the_inverse_dynamics(evaluations, gait, knee):
    g, b, e = evaluations[gait, knee]
    ss = [k for k, p in enumerate(e["phase"]) if p == "ss"]
    for k in (ss[0], ss[len(ss) // 2], ss[-1]):
        r = b.inverse_dynamics_single_support(e["x"][k], e["xd"][k], e["xdd"][k])
        np.testing.assert_allclose(r["torques"], e["torques"][k], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(r["reaction"], e["reaction"][k], rtol=1e-12, atol=1e-9)
        assert r["zmp_x"] == pytest.approx(e["zmp_x"][k], rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("gait", GAITS)
def test_joint_speeds_are_the_actuation_map_of_the_velocities(evaluations, gait):
    g, b, e = evaluations[gait, "crossed"]
    np.testing.assert_allclose(e["joint_speeds"], e["xd"] @ b.actuation_matrix(), atol=1e-12)


# --- names, JSON -----------------------------------------------------------------------


@pytest.mark.parametrize("gait", GAITS)
def test_constraint_names_and_record_json(evaluations, gait):
    g, b, e = evaluations[gait, "crossed"]
    p = g.initial_guess()
    names = g.constraint_names(p)
    assert len(names) == g.n_constraints
    name, phase, t = names[0]
    assert isinstance(name, str) and isinstance(t, float)
    phases = {ph for _, ph, _ in names}
    assert phases == ({"ss", "impact"} if gait == 1 else {"ds", "ss", "toe_impact", "heel_impact", "gait"})
    assert all(0.0 <= t <= e["duration"] + 1e-12 for _, _, t in names)
    record = json.loads(g.record_json(p))
    assert record["gait"] == gait and record["criterion"] == pytest.approx(e["criterion"])
    assert len(record["samples"]) == len(e["t"])
    assert [c["name"] for c in record["constraint_info"]] == [n for n, _, _ in names]
    np.testing.assert_allclose(record["constraints"], e["constraints"])
    np.testing.assert_allclose(record["samples"][3]["x"], e["x"][3])


# --- bad parameters ----------------------------------------------------------------------


def test_bad_params_raise_typed_errors():
    g = fbknee.Gait(1)
    p = g.initial_guess()
    for call in (g.evaluate, g.constraint_names, g.record_json):
        with pytest.raises(fbknee.DimensionError) as info:
            call(p[:5])
        assert (info.value.expected, info.value.got) == (16, 5)
        with pytest.raises(fbknee.DimensionError):
            call(list(p))
        with pytest.raises(fbknee.DimensionError):
            call(p.astype(np.float32))
        q = p.copy()
        q[3] = np.nan
        with pytest.raises(fbknee.NotFiniteError) as info:
            call(q)
        assert info.value.what == "params[3]"
    # The hip out of the legs' reach: nothing can be assembled.
    q = p.copy()
    q[1] = 2.0
    with pytest.raises(fbknee.OutOfReachError) as info:
        g.evaluate(q)
    assert isinstance(info.value, ValueError)
    q = p.copy()
    q[2] = -0.1
    with pytest.raises(fbknee.InvalidParameterError) as info:
        g.evaluate(q)
    assert info.value.field == "d"


# --- stubs -------------------------------------------------------------------------------


def stub_defaults(fn):
    return [ast.literal_eval(d) for d in fn.args.defaults]


def real_defaults(obj):
    return [
        p.default
        for p in inspect.signature(obj).parameters.values()
        if p.default is not inspect.Parameter.empty
    ]


@pytest.mark.parametrize("name", ["Gait", "GaitNlp", "OptimizeResult"])
def test_signatures_and_docstrings_match_the_stubs(name):
    cls = getattr(fbknee, name)
    assert cls.__doc__ and len(cls.__doc__) > 40
    for fn in stub_classes()[name].body:
        if not hasattr(fn, "args") or fn.name == "__repr__":
            continue
        if any(getattr(d, "id", None) == "property" for d in fn.decorator_list):
            doc = inspect.getdoc(getattr(cls, fn.name))
            assert doc and len(doc) > 10, f"{name}.{fn.name}"
            continue
        real = cls if fn.name == "__new__" else getattr(cls, fn.name)
        assert stub_params(fn) == real_params(real), f"{name}.{fn.name}"
        assert stub_defaults(fn) == real_defaults(real), f"{name}.{fn.name}"
        if fn.name != "__new__":
            doc = inspect.getdoc(real)
            assert doc and len(doc) > 10, f"{name}.{fn.name}"
