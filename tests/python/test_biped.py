"""fbknee.Biped: the reference states of tests/data/reference_states.json through the Python
API, structural invariants (mass matrix SPD, constraints satisfied by completed states,
inverse/forward round trips, full == reduced, Newton's balance by finite differences,
impacts), the typed errors, and the stubs of this class."""

import ast
import inspect
import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import fbknee
from fbknee import _fbknee

KNEES = ["crossed", "open", "revolute"]
G = 9.81


def arr(v):
    return np.asarray(v, dtype=np.float64)


def assert_close(what, got, want, tol=1e-9):
    """`|got - want| <= tol * max(1, |want|)` entrywise (the Rust tests' criterion)."""
    got, want = np.ravel(arr(got)), np.ravel(arr(want))
    assert got.shape == want.shape, f"{what}: shape {got.shape} != {want.shape}"
    err = np.abs(got - want) / np.maximum(1.0, np.abs(want))
    assert np.all(err <= tol), f"{what}: worst rel err {err.max():.3e} at {err.argmax()}"


@pytest.fixture(scope="module")
def bipeds():
    return {k: fbknee.Biped.default(k) for k in KNEES}


def random_single_support(b, rng):
    """A random consistent single-support state, knee flexions inside the usable range."""
    shin1, shin2 = rng.uniform(-0.3, 0.3), rng.uniform(-0.4, 0.2)
    q = arr(
        [
            rng.uniform(-0.3, 0.3),
            shin1,
            shin1 + rng.uniform(0.05, 0.8),
            shin2 + rng.uniform(0.05, 0.8),
            shin2,
            rng.uniform(-0.2, 0.2),
        ]
    )
    qd = rng.uniform(-2.0, 2.0, 6)
    qdd = rng.uniform(-5.0, 5.0, 6)
    return b.complete_single_support(q, qd, qdd)


DS_Q = arr([0.05, -0.25, 0.15, 0.35, 0.0])
DS_QD = arr([0.3, -0.5, 0.4, 0.2, 0.1])
DS_QDD = arr([1.0, -2.0, 1.5, 0.5, 0.3])
DS_STEP = 0.4


# --- construction and properties -------------------------------------------------------


@pytest.mark.parametrize("knee", KNEES)
def test_properties(bipeds, knee):
    b = bipeds[knee]
    four_bar = knee != "revolute"
    assert b.knee_kind == knee
    assert b.n == (13 if four_bar else 9)
    assert b.n_loop == (4 if four_bar else 0)
    assert len(b.coordinates) == b.n
    assert b.coordinates[:7] == [
        "q_foot1",
        "q_foot2",
        "q_shin1",
        "q_thigh1",
        "q_thigh2",
        "q_shin2",
        "q_trunk",
    ]
    assert b.coordinates[-2:] == ["x_hip", "y_hip"]
    assert b.torque_names == ["ankle1", "ankle2", "knee1", "hip1", "hip2", "knee2"]
    assert b.total_mass == pytest.approx(41.952 if four_bar else 40.752, abs=1e-12)
    assert b.model == fbknee.Model.default(knee)
    assert knee in repr(b)


def test_constructors_agree(tmp_path):
    m = fbknee.Model.default("open")
    path = tmp_path / "open.toml"
    m.to_file(path)
    for b in [fbknee.Biped.from_model(m), fbknee.Biped.from_file(path), fbknee.Biped.from_file(str(path))]:
        assert b.knee_kind == "open"
        assert b.model == m
    x, _, _ = random_single_support(fbknee.Biped.default("open"), np.random.default_rng(1))
    assert_close(
        "M", fbknee.Biped.from_file(path).mass_matrix(x), fbknee.Biped.default("open").mass_matrix(x), 0
    )


def test_edited_model_changes_the_biped(model_dict):
    heavy = fbknee.Model.from_dict({**model_dict, "trunk": {**model_dict["trunk"], "mass": 30.0}})
    b = fbknee.Biped.from_model(heavy)
    assert b.total_mass == pytest.approx(fbknee.Biped.default().total_mass + 30.0 - 24.97)


# --- the reference states --------------------------------------------------------------


def single_support_cases():
    import json
    from conftest import DATA

    with open(DATA / "reference_states.json") as f:
        return json.load(f)["single_support_cases"]


@pytest.mark.parametrize(
    "i", range(len(single_support_cases())), ids=lambda i: f"case{i}"
)
def test_reference_single_support_states(reference, bipeds, i):
    case = reference["single_support_cases"][i]
    b = bipeds[case["knee"]]
    n = case["n"]
    assert b.n == n
    x, xd, xdd = b.complete_single_support(arr(case["q6"]), arr(case["qd6"]), arr(case["qdd6"]))
    for a in (x, xd, xdd):
        assert a.shape == (n,) and a.dtype == np.float64 and a.flags.c_contiguous
    assert_close("x", x, case["x"])
    assert_close("xd", xd, case["xd"])
    assert_close("xdd", xdd, case["xdd"])
    m = b.mass_matrix(x)
    assert m.shape == (n, n)
    assert_close("M", m, case["M"])  # row-major, as numpy ravel
    assert_close("h", b.bias_forces(x, xd), case["h"])
    assert_close("gravity", b.gravity_forces(x), case["gravity"])
    d = b.actuation_matrix()
    assert d.shape == (n, 6)
    assert_close("D_Gamma", d, case["D_Gamma"])
    jl = b.loop_jacobian(x)
    assert jl.shape == (b.n_loop, n)
    assert_close("J_loop", jl, case["J_loop"])
    assert_close("Jdot_loop_xd", b.loop_jdot_xd(x, xd), case["Jdot_loop_xd"])
    jc, jcd = b.contact_jacobian(x, xd, "flat1")
    assert jc.shape == (3, n) and jcd.shape == (3,)
    assert_close("J_c1", jc, case["J_c1"])
    assert_close("Jdot_c1_xd", jcd, case["Jdot_c1_xd"])
    for reduced in (False, True):
        f = b.inverse_dynamics_single_support(x, xd, xdd, reduced=reduced)
        tag = "reduced " if reduced else ""
        assert_close(tag + "Gamma", f["torques"], case["Gamma"])
        assert_close(tag + "f_loop", f["loop_forces"], case["f_loop"])
        assert_close(tag + "r1", f["reaction"], case["r1"])
        assert_close(tag + "zmp", f["zmp_x"], case["zmp_x_rel_ankle1"])
    assert_close("com", b.com(x), case["com"])
    assert_close("com (points)", b.points(x)["com"], case["com"])
    assert_close("mass", b.total_mass, case["total_mass"])
    assert_close("kinetic", b.kinetic_energy(x, xd), case["kinetic"])
    assert_close("potential", b.potential_energy(x), case["potential"])
    # The stance foot's contact holds: sole point below the ankle at (0, 0), foot flat.
    assert_close("contact", b.contact_position(x, "flat1"), [0.0, 0.0, 0.0], 1e-12)
    assert_close("loop residual", b.loop_residual(x), np.zeros(b.n_loop), 1e-12)


@pytest.mark.parametrize("i", range(2), ids=lambda i: f"case{i}")
def test_reference_impacts(reference, bipeds, i):
    case = reference["impact_cases"][i]
    b = bipeds[case["knee"]]
    x, xdm = arr(case["x"]), arr(case["xd_minus"])
    imp = b.impact(x, xdm, after=["flat2"], leaving=["flat1"])
    assert_close("xd+", imp["xd_plus"], case["xd_plus"])
    assert_close("loop", imp["loop_impulses"], case["impulse_loop"])
    assert len(imp["contacts"]) == 1
    c = imp["contacts"][0]
    assert c["kind"] == "flat" and c["leg"] == 2
    assert_close("foot2", c["impulse"], case["impulse_foot2_flat"])
    assert_close("cop", c["cop_x"], case["impulse_cop_x_rel_ankle2"])
    before, after = imp["kinetic"]
    assert_close("kinetic-", before, case["kinetic_minus"])
    assert_close("kinetic+", after, case["kinetic_plus"])
    assert imp["foot_vy_plus"].shape == (2, 2)
    assert_close("heel1 vy+", imp["foot_vy_plus"][0, 0], case["foot1_heel_vy_plus"])
    assert_close("toe1 vy+", imp["foot_vy_plus"][0, 1], case["foot1_toe_vy_plus"])
    sole2 = b.points(x)["sole2"]
    assert_close("L-", b.angular_momentum(x, xdm, sole2), case["ang_mom_about_sole2_minus"])
    assert_close("L+", b.angular_momentum(x, imp["xd_plus"], sole2), case["ang_mom_about_sole2_plus"])
    v = case["validity"]
    assert imp["validity"] == {
        "normal_impulse_positive": v["normal_impulse_positive"],
        "friction_cone": v["friction_cone_f0p7"],
        "cop_inside_foot": v["cop_inside_foot2"],
        "leaving_upwards": v["foot1_leaves_upwards"],
    }
    # The defaults are gait 1's flat landing.
    assert_close("defaults", b.impact(x, xdm)["xd_plus"], imp["xd_plus"], 0)


# --- invariants -------------------------------------------------------------------------


@pytest.mark.parametrize("knee", KNEES)
def test_mass_matrix_symmetric_positive_definite(bipeds, knee):
    b = bipeds[knee]
    rng = np.random.default_rng(11)
    for _ in range(30):
        x, xd, _ = random_single_support(b, rng)
        m = b.mass_matrix(x)
        assert np.max(np.abs(m - m.T)) < 1e-14
        assert np.linalg.eigvalsh(m).min() > 0.0
        # Kinetic energy is the quadratic form of the mass matrix.
        assert b.kinetic_energy(x, xd) == pytest.approx(0.5 * xd @ m @ xd, rel=1e-12)
        # h(x, 0) is gravity alone.
        assert_close("h(x,0)", b.bias_forces(x, np.zeros(b.n)), b.gravity_forces(x), 1e-12)


@pytest.mark.parametrize("knee", KNEES)
def test_completed_states_satisfy_the_constraints(bipeds, knee):
    b = bipeds[knee]
    rng = np.random.default_rng(12)
    for _ in range(10):
        x, xd, xdd = random_single_support(b, rng)
        jl, jc = b.loop_jacobian(x), b.contact_jacobian(x, xd, "flat1")[0]
        assert_close("loop pos", b.loop_residual(x), np.zeros(b.n_loop), 1e-12)
        assert_close("loop vel", jl @ xd, np.zeros(b.n_loop), 1e-11)
        assert_close("loop acc", jl @ xdd + b.loop_jdot_xd(x, xd), np.zeros(b.n_loop), 1e-10)
        jc, jcd = b.contact_jacobian(x, xd, "flat1")
        assert_close("contact vel", jc @ xd, np.zeros(3), 1e-11)
        assert_close("contact acc", jc @ xdd + jcd, np.zeros(3), 1e-10)
        assert_close("ankle", b.points(x)["ankle1"], [0.0, b.model.to_dict()["foot"]["ankle_height"]], 1e-12)


@pytest.mark.parametrize("knee", KNEES)
def test_momenta_and_points(bipeds, knee):
    b = bipeds[knee]
    x, xd, _ = random_single_support(b, np.random.default_rng(13))
    assert_close("p", b.linear_momentum(x, xd), b.total_mass * b.com_velocity(x, xd), 1e-12)
    p = b.points(x)
    assert set(p) >= {"hip", "trunk_top", "com", "ankle1", "heel2", "toe2", "sole1", "K_t1", "A2"}
    assert all(v.shape == (2,) and v.dtype == np.float64 for v in p.values())
    assert_close("hip", p["hip"], x[-2:], 0)
    for leg in ("1", "2"):
        assert_close("heel", b.contact_position(x, "heel" + leg), p["heel" + leg], 0)
        assert_close("toe", b.contact_position(x, "toe" + leg), p["toe" + leg], 0)
    # Angular momentum about two points differs by the moment of the linear momentum.
    o, q = arr([0.0, 0.0]), arr([0.3, -0.1])
    r = q - o
    lin = b.linear_momentum(x, xd)
    assert b.angular_momentum(x, xd, q) == pytest.approx(
        b.angular_momentum(x, xd, o) - (r[0] * lin[1] - r[1] * lin[0]), rel=1e-12, abs=1e-12
    )


@pytest.mark.parametrize("knee", KNEES)
def test_inverse_forward_round_trip_single_support(bipeds, knee):
    b = bipeds[knee]
    rng = np.random.default_rng(14)
    for _ in range(10):
        x, xd, xdd = random_single_support(b, rng)
        f = b.inverse_dynamics_single_support(x, xd, xdd)
        fd = b.forward_dynamics(x, xd, f["torques"], contacts=["flat1"])
        assert_close("xdd", fd["xdd"], xdd, 1e-8)
        assert_close(
            "multipliers", fd["multipliers"], np.concatenate([f["loop_forces"], f["reaction"]]), 1e-8
        )
        assert_close("default contacts", b.forward_dynamics(x, xd, f["torques"])["xdd"], fd["xdd"], 0)
        # The equation of motion itself.
        lhs = b.mass_matrix(x) @ xdd + b.bias_forces(x, xd)
        rhs = (
            b.actuation_matrix() @ f["torques"]
            + b.loop_jacobian(x).T @ f["loop_forces"]
            + b.contact_jacobian(x, xd, "flat1")[0].T @ f["reaction"]
        )
        assert_close("EoM", lhs, rhs, 1e-9)


@pytest.mark.parametrize("knee", KNEES)
def test_full_and_reduced_models_agree(bipeds, knee):
    b = bipeds[knee]
    rng = np.random.default_rng(15)
    for _ in range(10):
        x, xd, xdd = random_single_support(b, rng)
        full = b.inverse_dynamics_single_support(x, xd, xdd)
        red = b.inverse_dynamics_single_support(x, xd, xdd, reduced=True)
        for key in ("torques", "loop_forces", "reaction", "zmp_x"):
            assert_close(key, red[key], full[key], 1e-9)


def trajectory(t):
    """A smooth single-support motion of the six independent coordinates, with rates."""
    q0 = arr([0.1, -0.1, 0.2, 0.4, 0.1, 0.02])
    amp = arr([0.2, 0.15, 0.2, 0.3, 0.2, 0.05])
    w = arr([3.0, 2.0, 2.5, 3.5, 4.0, 1.5])
    ph = arr([0.0, 0.3, 0.7, 1.1, 1.9, 2.3])
    s, c = np.sin(w * t + ph), np.cos(w * t + ph)
    return q0 + amp * s, amp * w * c, -amp * w * w * s


@pytest.mark.parametrize("knee", KNEES)
def test_newton_balance_by_finite_differences(bipeds, knee):
    """m a_com = r + m g with a_com from central differences of com() along a smooth
    trajectory: the ground reaction of inverse dynamics is the only external force."""
    b = bipeds[knee]
    m, h = b.total_mass, 1e-3
    for t in np.linspace(0.0, 1.0, 9):
        com = [b.com(b.complete_single_support(*trajectory(t + k * h))[0]) for k in (-1, 0, 1)]
        a_com = (com[2] - 2 * com[1] + com[0]) / h**2
        v_com = (com[2] - com[0]) / (2 * h)
        x, xd, xdd = b.complete_single_support(*trajectory(t))
        assert_close("v_com", b.com_velocity(x, xd), v_com, 1e-5)
        for reduced in (False, True):
            r = b.inverse_dynamics_single_support(x, xd, xdd, reduced=reduced)["reaction"]
            force = r[:2] + m * arr([0.0, -G])
            np.testing.assert_allclose(m * a_com, force, rtol=0, atol=1e-6 * m * G)


@pytest.mark.parametrize("knee", KNEES)
def test_double_support(bipeds, knee):
    b = bipeds[knee]
    x, xd, xdd = b.complete_double_support(DS_Q, DS_QD, DS_QDD, DS_STEP)
    foot = b.model.to_dict()["foot"]
    l_p, L_p = foot["heel_to_ankle"], foot["length"]
    assert_close("heel1", b.contact_position(x, "heel1"), [-l_p, 0.0], 1e-12)
    assert_close("toe2", b.contact_position(x, "toe2"), [L_p - l_p - DS_STEP, 0.0], 1e-12)
    for c in ("heel1", "toe2"):
        j, jd = b.contact_jacobian(x, xd, c)
        assert_close(c + " vel", j @ xd, [0.0, 0.0], 1e-11)
        assert_close(c + " acc", j @ xdd + jd, [0.0, 0.0], 1e-10)
    assert x[b.coordinates.index("q_thigh2")] > x[b.coordinates.index("q_shin2")]  # flexed
    f = b.inverse_dynamics_double_support(x, xd, xdd, 20.0)
    assert f["rear_toe"][0] == 20.0
    fd = b.forward_dynamics(x, xd, f["torques"], contacts=["heel1", "toe2"])
    assert_close("xdd", fd["xdd"], xdd, 1e-8)
    assert_close(
        "multipliers",
        fd["multipliers"],
        np.concatenate([f["loop_forces"], f["front_heel"], f["rear_toe"]]),
        1e-8,
    )
    # The other branch closes the rear leg hyper-extended.
    x2, _, _ = b.complete_double_support(DS_Q, DS_QD, DS_QDD, DS_STEP, rear_branch="extended")
    assert x2[b.coordinates.index("q_thigh2")] < x2[b.coordinates.index("q_shin2")]
    x3, _, _ = b.complete_double_support(
        DS_Q, DS_QD, DS_QDD, DS_STEP, rear_branch="smallest_non_negative"
    )
    assert_close("smallest_non_negative", x3, x, 0)


@pytest.mark.parametrize("knee", KNEES)
def test_impacts_conserve_angular_momentum_and_lose_energy(bipeds, knee):
    b = bipeds[knee]
    rng = np.random.default_rng(16)
    for _ in range(5):
        x, xd, _ = random_single_support(b, rng)
        # A flat landing of foot 2, wherever it is (the impact does not need it on the ground).
        imp = b.impact(x, xd)
        before, after = imp["kinetic"]
        assert after <= before + 1e-12
        # Loop impulses are internal and the flat impulse acts at foot 2's sole point plus
        # a couple: about that point the angular momentum jumps by the couple alone.
        c = imp["contacts"][0]
        sole2 = b.points(x)["sole2"]
        dl = b.angular_momentum(x, imp["xd_plus"], sole2) - b.angular_momentum(x, xd, sole2)
        assert dl == pytest.approx(c["impulse"][2], rel=1e-9, abs=1e-9)
        j, _ = b.contact_jacobian(x, xd, "flat2")
        assert_close("foot2 at rest", j @ imp["xd_plus"], np.zeros(3), 1e-10)
        assert_close("loops", b.loop_jacobian(x) @ imp["xd_plus"], np.zeros(b.n_loop), 1e-10)
        # Both feet staying: both at rest afterwards.
        both = b.impact(x, xd, after=["flat1", "flat2"], leaving=[])
        assert [c["leg"] for c in both["contacts"]] == [1, 2]
        for name in ("flat1", "flat2"):
            j, _ = b.contact_jacobian(x, xd, name)
            assert_close(name, j @ both["xd_plus"], np.zeros(3), 1e-10)
        assert both["kinetic"][1] <= after + 1e-12


def test_heel_landing_conserves_angular_momentum_about_the_pivot(bipeds):
    b = bipeds["crossed"]
    x, xd, _ = random_single_support(b, np.random.default_rng(17))
    imp = b.impact(x, xd, after=["heel2"], leaving=["flat1"])
    c = imp["contacts"][0]
    assert c["kind"] == "heel" and c["leg"] == 2 and c["cop_x"] is None
    assert c["impulse"].shape == (2,)
    heel2 = b.points(x)["heel2"]
    assert b.angular_momentum(x, imp["xd_plus"], heel2) == pytest.approx(
        b.angular_momentum(x, xd, heel2), rel=1e-9, abs=1e-9
    )
    assert imp["foot_vy_plus"][1, 0] == pytest.approx(0.0, abs=1e-10)


def test_heavy_calls_run_in_threads(bipeds):
    b = bipeds["crossed"]
    states = [random_single_support(b, np.random.default_rng(s)) for s in range(8)]

    def work(s):
        x, xd, xdd = s
        f = b.inverse_dynamics_single_support(x, xd, xdd)
        return b.forward_dynamics(x, xd, f["torques"])["xdd"]

    with ThreadPoolExecutor(4) as pool:
        results = list(pool.map(work, states))
    for s, r in zip(states, results):
        assert_close("thread", r, work(s), 0)


# --- errors ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def state(bipeds):
    return random_single_support(bipeds["crossed"], np.random.default_rng(18))


def test_wrong_lengths_raise_dimension_error(bipeds, state):
    b = bipeds["crossed"]
    x, xd, xdd = state
    short = x[:-1]
    calls = [
        lambda: b.mass_matrix(short),
        lambda: b.bias_forces(x, short),
        lambda: b.gravity_forces(short),
        lambda: b.loop_jacobian(short),
        lambda: b.loop_jdot_xd(short, xd),
        lambda: b.loop_residual(short),
        lambda: b.contact_jacobian(short, xd, "flat1"),
        lambda: b.contact_position(short, "toe2"),
        lambda: b.points(short),
        lambda: b.com(short),
        lambda: b.com_velocity(x, short),
        lambda: b.kinetic_energy(short, xd),
        lambda: b.potential_energy(short),
        lambda: b.linear_momentum(x, short),
        lambda: b.angular_momentum(x, xd, np.zeros(3)),
        lambda: b.complete_single_support(np.zeros(5), np.zeros(6), np.zeros(6)),
        lambda: b.complete_single_support(np.zeros(6), np.zeros(6), np.zeros(7)),
        lambda: b.complete_double_support(np.zeros(6), np.zeros(5), np.zeros(5), 0.4),
        lambda: b.inverse_dynamics_single_support(x, xd, short),
        lambda: b.inverse_dynamics_single_support(short, xd, xdd, reduced=True),
        lambda: b.inverse_dynamics_double_support(x, short, xdd, 0.0),
        lambda: b.forward_dynamics(x, xd, np.zeros(5)),
        lambda: b.forward_dynamics(short, xd, np.zeros(6)),
        lambda: b.impact(x, short),
        lambda: bipeds["revolute"].mass_matrix(x),  # 13 entries for a 9-coordinate biped
    ]
    for i, call in enumerate(calls):
        with pytest.raises(fbknee.DimensionError) as e:
            call()
        assert isinstance(e.value, ValueError), i
        assert e.value.expected != e.value.got, i
    with pytest.raises(fbknee.DimensionError) as e:
        b.mass_matrix(short)
    assert (e.value.what, e.value.expected, e.value.got) == ("x", 13, 12)


def test_non_arrays_raise_dimension_error(bipeds, state):
    b = bipeds["crossed"]
    x, xd, _ = state
    for bad in [list(x), x.astype(np.float32), x.reshape(1, -1), 1.0]:
        with pytest.raises(fbknee.DimensionError):
            b.mass_matrix(bad)
    with pytest.raises(fbknee.DimensionError):
        b.complete_single_support([0.0] * 6, np.zeros(6), np.zeros(6))
    # Any strides are fine.
    wide = np.zeros(2 * b.n)
    wide[::2] = x
    assert_close("strided", b.mass_matrix(wide[::2]), b.mass_matrix(x), 0)


def test_non_finite_inputs_raise_not_finite_error(bipeds, state):
    b = bipeds["crossed"]
    x, xd, xdd = state
    nan = x.copy()
    nan[3] = math.nan
    inf = xd.copy()
    inf[0] = math.inf
    calls = [
        (lambda: b.mass_matrix(nan), "x[3]"),
        (lambda: b.bias_forces(x, inf), "xd[0]"),
        (lambda: b.points(nan), "x[3]"),
        (lambda: b.com(nan), "x[3]"),
        (lambda: b.contact_jacobian(x, inf, "flat1"), "xd[0]"),
        (lambda: b.angular_momentum(x, xd, arr([0.0, math.nan])), "point[1]"),
        (lambda: b.complete_single_support(arr([0, 0, math.nan, 0, 0, 0]), np.zeros(6), np.zeros(6)), "q[2]"),
        (lambda: b.complete_double_support(DS_Q, DS_QD, DS_QDD, math.nan), "step"),
        (lambda: b.inverse_dynamics_single_support(x, xd, nan), "xdd[3]"),
        (lambda: b.inverse_dynamics_double_support(x, xd, xdd, math.nan), "rear_toe_fx"),
        (lambda: b.forward_dynamics(x, xd, arr([0, 0, 0, math.inf, 0, 0])), "torques[3]"),
        (lambda: b.impact(nan, xd), "x[3]"),
    ]
    for call, what in calls:
        with pytest.raises(fbknee.NotFiniteError) as e:
            call()
        assert isinstance(e.value, ValueError)
        assert e.value.what == what


def test_bad_option_strings_raise_unknown_option_error(bipeds, state):
    b = bipeds["crossed"]
    x, xd, _ = state
    calls = [
        lambda: b.contact_jacobian(x, xd, "flat3"),
        lambda: b.contact_jacobian(x, xd, "knee1"),
        lambda: b.contact_position(x, "heel"),
        lambda: b.contact_position(x, ""),
        lambda: b.forward_dynamics(x, xd, np.zeros(6), contacts=["toe1", "sole2"]),
        lambda: b.impact(x, xd, after=["flat"]),
        lambda: b.impact(x, xd, leaving=["flat0"]),
        lambda: b.complete_double_support(DS_Q, DS_QD, DS_QDD, DS_STEP, rear_branch="bent"),
        lambda: fbknee.Biped.default("prismatic"),
    ]
    for call in calls:
        with pytest.raises(fbknee.UnknownOptionError) as e:
            call()
        assert isinstance(e.value, ValueError)
    with pytest.raises(fbknee.UnknownOptionError) as e:
        b.contact_jacobian(x, xd, "flat3")
    assert (e.value.what, e.value.value) == ("contact", "flat3")
    assert "heel2" in e.value.expected
    # Names are case-insensitive.
    assert_close("Flat1", b.contact_position(x, "Flat1"), b.contact_position(x, "flat1"), 0)


def test_two_contacts_on_one_foot_raise_singular_error(bipeds, state):
    b = bipeds["crossed"]
    x, xd, _ = state
    with pytest.raises(fbknee.SingularError):
        b.forward_dynamics(x, xd, np.zeros(6), contacts=["flat1", "heel1"])
    with pytest.raises(fbknee.SingularError):
        b.impact(x, xd, after=["flat2", "flat2"])


@pytest.mark.parametrize("knee", KNEES)
def test_unreachable_double_support_raises_out_of_reach_error(bipeds, knee):
    b = bipeds[knee]
    for branch in ("flexed", "extended", "smallest_non_negative"):
        with pytest.raises(fbknee.OutOfReachError) as e:
            b.complete_double_support(DS_Q, DS_QD, DS_QDD, 2.0, rear_branch=branch)
        assert isinstance(e.value, ValueError)
        assert e.value.value > e.value.hi


def test_from_file_errors(tmp_path):
    with pytest.raises(fbknee.IoError):
        fbknee.Biped.from_file(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("not = [valid")
    with pytest.raises(fbknee.ParseError):
        fbknee.Biped.from_file(bad)


# --- the class against its stub -------------------------------------------------------


def test_biped_stub_signatures_and_docstrings():
    """test_stubs.py checks names both ways for every class; this adds Biped's parameter
    lists, defaults and docstrings."""
    from test_stubs import decorators, real_params, stub_classes, stub_params

    cls = _fbknee.Biped
    assert cls.__doc__ and len(cls.__doc__) > 40
    for fn in stub_classes()["Biped"].body:
        if not isinstance(fn, ast.FunctionDef) or fn.name == "__repr__":
            continue
        doc = inspect.getdoc(getattr(cls, fn.name))
        assert doc and len(doc) > 10, fn.name
        if "property" in decorators(fn):
            continue
        real = getattr(cls, fn.name)
        assert stub_params(fn) == real_params(real), fn.name
        defaults = [ast.literal_eval(d) for d in fn.args.defaults]
        real_defaults = [
            p.default
            for p in inspect.signature(real).parameters.values()
            if p.default is not inspect.Parameter.empty
        ]
        assert defaults == real_defaults, fn.name
