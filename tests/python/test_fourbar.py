"""fbknee.FourBar (crates/fbknee-py/src/fourbar.rs): the reference table of an independent
implementation, the vectorised curve, singularities, the motor map and its inverse, and
bad input raising typed exceptions."""

import math
import threading

import numpy as np
import pytest

import fbknee
from conftest import with_knee

TOL = 1e-9
KINDS = ["crossed", "open"]
PLACES = ["shin_b", "shin_a", "thigh_c", "thigh_d", "flexion"]
CURVE_KEYS = [
    "theta",
    "alpha",
    "dalpha_dtheta",
    "dtheta_dalpha",
    "d2theta_dalpha2",
    "mu",
    "beta",
    "phi_b",
    "phi_d",
    "icr_x",
    "icr_y",
    "k_t_x",
    "k_t_y",
]


def partial_four_bar(model_dict):
    """A triple rocker (c = d = 0.02) that assembles over the knee's range but ends at
    assembly limits near +-151 deg."""
    return fbknee.FourBar.from_model(
        fbknee.Model.from_dict(with_knee(model_dict, c=0.02, d=0.02))
    )


def is_plain_vector(x, n):
    return (
        isinstance(x, np.ndarray)
        and x.dtype == np.float64
        and x.shape == (n,)
        and x.flags.c_contiguous
        and x.flags.writeable
    )


@pytest.mark.parametrize("kind", KINDS)
def test_pose_matches_reference_table(kind, reference):
    fb = fbknee.FourBar(kind)
    rows = reference["fourbar"][kind]["table"]
    assert len(rows) == 6
    for row in rows:
        theta = math.radians(row["theta_deg"])
        p = fb.pose(theta)
        # In the shin frame q_shin = 0, so the bar angles are the reference's q_bc, q_ad.
        assert p["theta"] == theta
        assert p["phi_b"] == pytest.approx(row["q_bc"], abs=TOL)
        assert p["phi_d"] == pytest.approx(row["q_ad"], abs=TOL)
        assert math.degrees(p["beta"]) == pytest.approx(row["beta_deg"], abs=TOL)
        assert p["mu"] == pytest.approx(row["mu"], abs=TOL)
        np.testing.assert_allclose(p["icr"], row["icr_rel_A_shin_frame"], rtol=0, atol=TOL)
        np.testing.assert_allclose(p["K_t"], row["K_t_rel_K_s"], rtol=0, atol=TOL)
        np.testing.assert_allclose(p["C"], row["C"], rtol=0, atol=TOL)
        np.testing.assert_allclose(p["D"], row["D"], rtol=0, atol=TOL)
        assert fb.motor_state(theta)[1] == pytest.approx(row["dalpha_dtheta"], abs=TOL)


def test_pose_arrays_and_fixed_points():
    p = fbknee.FourBar().pose(0.5)
    for key in ["dphi", "ddphi", "A", "B", "C", "D", "K_t", "dk_t", "ddk_t", "icr"]:
        assert is_plain_vector(p[key], 2), key
    np.testing.assert_array_equal(p["A"], [-0.0145, 0.0])
    np.testing.assert_array_equal(p["B"], [0.0145, 0.0])
    # K_t is the midpoint of CD and the thigh bar keeps its length.
    np.testing.assert_allclose(p["K_t"], 0.5 * (p["C"] + p["D"]), atol=1e-15)
    assert np.linalg.norm(p["D"] - p["C"]) == pytest.approx(0.015, abs=1e-14)


@pytest.mark.parametrize("kind", KINDS)
def test_pose_derivatives_against_finite_differences(kind):
    fb = fbknee.FourBar(kind)
    h, theta = 1e-6, 0.4
    lo, mid, hi = fb.pose(theta - h), fb.pose(theta), fb.pose(theta + h)
    d_phi = [(hi[k] - lo[k]) / (2 * h) for k in ("phi_b", "phi_d")]
    np.testing.assert_allclose(mid["dphi"], d_phi, atol=1e-7)
    np.testing.assert_allclose(mid["dk_t"], (hi["K_t"] - lo["K_t"]) / (2 * h), atol=1e-9)
    np.testing.assert_allclose(mid["ddk_t"], (hi["dk_t"] - lo["dk_t"]) / (2 * h), atol=1e-7)


def test_properties_and_repr():
    fb = fbknee.FourBar()
    assert (fb.a, fb.b, fb.c, fb.d) == (0.029, 0.035, 0.015, 0.025)
    assert (fb.kind, fb.motor) == ("crossed", "shin_b")
    assert fb.branch in (1.0, -1.0)
    assert repr(fb).startswith("FourBar(kind='crossed', motor='shin_b', a=0.029")
    assert fbknee.FourBar("open").kind == "open"


@pytest.mark.parametrize("place", PLACES)
def test_every_motor_place(place):
    fb = fbknee.FourBar("open", motor=place)
    assert fb.motor == place
    angle, d1, d2 = fb.motor_state(0.2)
    assert all(math.isfinite(x) for x in (angle, d1, d2))
    if place == "flexion":
        assert (angle, d1, d2) == (0.2, 1.0, 0.0)


def test_from_model():
    assert fbknee.FourBar.from_model(fbknee.Model.default()) == fbknee.FourBar()
    assert fbknee.FourBar.from_model(fbknee.Model.default("open")) == fbknee.FourBar("open")
    assert fbknee.FourBar() != fbknee.FourBar("open")
    with pytest.raises(fbknee.UnknownOptionError, match="revolute"):
        fbknee.FourBar.from_model(fbknee.Model.default("revolute"))


@pytest.mark.parametrize(
    "args", [("revolute",), ("bogus",), ("crossed", "knee_b"), ("Crossed ", "hip")]
)
def test_unknown_kinds_and_places(args):
    with pytest.raises(fbknee.UnknownOptionError):
        fbknee.FourBar(*args)


def test_grashof():
    assert fbknee.FourBar().grashof() == "double_rocker"
    assert fbknee.FourBar("open").grashof() == "double_rocker"


@pytest.mark.parametrize("kind", KINDS)
def test_curve_shapes_dtypes_and_values(kind):
    fb = fbknee.FourBar(kind)
    theta = np.linspace(-0.5, 1.7, 23)
    c = fb.curve(theta)
    assert list(c) == CURVE_KEYS
    for key, column in c.items():
        assert is_plain_vector(column, theta.size), key
    np.testing.assert_array_equal(c["theta"], theta)
    for i in (0, 7, 22):
        p = fb.pose(theta[i])
        angle, d1, d2 = fb.motor_state(theta[i])
        assert c["phi_b"][i] == p["phi_b"] and c["phi_d"][i] == p["phi_d"]
        assert c["mu"][i] == p["mu"] and c["beta"][i] == p["beta"]
        assert (c["alpha"][i], c["dalpha_dtheta"][i]) == (angle, d1)
        assert c["dtheta_dalpha"][i] == pytest.approx(1 / d1, rel=1e-15)
        assert c["d2theta_dalpha2"][i] == pytest.approx(-d2 / d1**3, rel=1e-15)
        assert (c["icr_x"][i], c["icr_y"][i]) == tuple(p["icr"])
        assert (c["k_t_x"][i], c["k_t_y"][i]) == tuple(p["K_t"])


def test_curve_of_strided_and_empty_arrays():
    fb = fbknee.FourBar()
    base = np.linspace(0.0, 1.0, 11)
    strided = base[::2]
    assert not strided.flags.c_contiguous
    np.testing.assert_array_equal(fb.curve(strided)["mu"], fb.curve(strided.copy())["mu"])
    empty = fb.curve(np.array([], dtype=np.float64))
    assert all(is_plain_vector(v, 0) for v in empty.values())


@pytest.mark.parametrize(
    "bad",
    [
        [0.1, 0.2],
        0.3,
        np.zeros((2, 3)),
        np.array(0.3),
        np.zeros(3, dtype=np.float32),
        np.arange(3),
    ],
    ids=["list", "scalar", "2-D", "0-D", "float32", "int"],
)
def test_curve_refuses_other_arrays(bad):
    with pytest.raises(fbknee.DimensionError, match="theta") as e:
        fbknee.FourBar().curve(bad)
    assert isinstance(e.value, ValueError)
    assert e.value.what == "theta"


def test_curve_dimension_error_carries_the_ndim():
    with pytest.raises(fbknee.DimensionError, match="1-D") as e:
        fbknee.FourBar().curve(np.zeros((2, 3)))
    assert (e.value.expected, e.value.got) == (1, 2)


def test_curve_names_the_non_finite_entry():
    with pytest.raises(fbknee.NotFiniteError, match=r"theta\[2\]") as e:
        fbknee.FourBar().curve(np.array([0.0, 0.1, np.nan, 0.3]))
    assert e.value.what == "theta[2]"


def test_curve_and_pose_refuse_unassemblable_flexion(model_dict):
    fb = partial_four_bar(model_dict)
    with pytest.raises(fbknee.CannotAssembleError) as e:
        fb.pose(2.8)
    assert e.value.theta == 2.8
    assert e.value.theta_deg == pytest.approx(math.degrees(2.8))
    with pytest.raises(fbknee.CannotAssembleError):
        fb.curve(np.array([0.0, 1.0, 2.8]))


def test_curve_is_thread_safe_with_the_gil_released():
    fb = fbknee.FourBar()
    theta = np.linspace(-1.5, 1.5, 20001)
    want = fb.curve(theta)["alpha"]
    results = [None] * 4

    def work(i):
        results[i] = fb.curve(theta)["alpha"]

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for r in results:
        np.testing.assert_array_equal(r, want)


@pytest.mark.parametrize("kind", KINDS)
def test_singularities_are_dead_points_with_mu_zero(kind):
    fb = fbknee.FourBar(kind)
    s = fb.singularities()
    assert len(s) == 2
    assert [t for t, _ in s] == sorted(t for t, _ in s)
    for theta, what in s:
        assert what == "motor_dead_point"
        assert -math.pi < theta <= math.pi
        assert fb.pose(theta)["mu"] == pytest.approx(0.0, abs=1e-9)
        assert fb.motor_state(theta)[1] == pytest.approx(0.0, abs=1e-9)
    lo, hi = fb.usable_range()
    assert (lo, hi) == (s[0][0], s[1][0])
    assert lo < 0.0 < hi
    assert fb.pose(0.5 * hi)["mu"] > 0.1


def test_assembly_limits(model_dict):
    fb = partial_four_bar(model_dict)
    kinds = dict((round(t, 6), k) for t, k in fb.singularities())
    limits = sorted(t for t, k in fb.singularities() if k == "assembly_limit")
    assert len(limits) == 2 and "motor_dead_point" in kinds.values()
    top = limits[1]
    fb.pose(top - 1e-3)
    with pytest.raises(fbknee.CannotAssembleError):
        fb.pose(top + 1e-3)


@pytest.mark.parametrize("kind", KINDS)
def test_motor_inversion_round_trip(kind):
    fb = fbknee.FourBar(kind)
    lo, hi = fb.usable_range()
    for theta in np.linspace(lo + 1e-3, hi - 1e-3, 41):
        alpha = fb.motor_state(theta)[0]
        assert fb.theta_from_motor(alpha) == pytest.approx(theta, abs=1e-9)


def test_motor_state_derivatives_against_finite_differences():
    fb = fbknee.FourBar()
    h, theta = 1e-6, 0.7
    lo, mid, hi = fb.motor_state(theta - h), fb.motor_state(theta), fb.motor_state(theta + h)
    assert mid[1] == pytest.approx((hi[0] - lo[0]) / (2 * h), abs=1e-8)
    assert mid[2] == pytest.approx((hi[1] - lo[1]) / (2 * h), abs=1e-7)


def test_motor_out_of_reach_and_not_finite():
    fb = fbknee.FourBar()
    with pytest.raises(fbknee.OutOfReachError, match="motor angle") as e:
        fb.theta_from_motor(3.0)
    assert e.value.value == 3.0
    assert e.value.lo < e.value.hi < 3.0
    with pytest.raises(fbknee.NotFiniteError):
        fb.theta_from_motor(math.nan)


def test_bar_angles():
    fb = fbknee.FourBar()
    q_shin, q_thigh = 0.1, 0.6
    q_bc, q_ad = fb.bar_angles(q_shin, q_thigh)
    p = fb.pose(q_thigh - q_shin)
    assert q_bc == pytest.approx(q_shin + p["phi_b"], abs=1e-15)
    assert q_ad == pytest.approx(q_shin + p["phi_d"], abs=1e-15)
    with pytest.raises(fbknee.NotFiniteError, match="q_shin"):
        fb.bar_angles(math.nan, 0.0)
    with pytest.raises(fbknee.NotFiniteError, match="q_thigh"):
        fb.bar_angles(0.0, math.inf)


@pytest.mark.parametrize("kind", KINDS)
def test_freudenstein_vanishes_on_the_loop(kind):
    fb = fbknee.FourBar(kind)
    for theta in np.linspace(-1.0, 1.0, 9):
        p = fb.pose(theta)
        assert abs(fb.freudenstein(p["phi_b"], theta)) < 1e-15
    assert abs(fb.freudenstein(p["phi_b"] + 0.1, theta)) > 1e-6
    with pytest.raises(fbknee.NotFiniteError, match="phi_b"):
        fb.freudenstein(math.nan, 0.0)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_pose_refuses_non_finite(bad):
    with pytest.raises(fbknee.NotFiniteError, match="theta"):
        fbknee.FourBar().pose(bad)
    with pytest.raises(ValueError):
        fbknee.FourBar().motor_state(bad)


def test_pose_wants_a_number():
    with pytest.raises(TypeError):
        fbknee.FourBar().pose("0.3")
