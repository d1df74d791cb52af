"""Gait 2's heel strike as a cone of landing velocities (benches/peers/heel_strike_cone.py,
docs/MODEL.md): with the stance foot flat and the knee loops closed, the impact's impulses
are linear in the swing heel's pre-impact velocity, and the gait's own heel-strike
constraint rows are the cone's half-planes evaluated at the impact."""

import sys
from pathlib import Path

import numpy as np
import pytest

import fbknee

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benches" / "peers"))
import heel_strike_cone  # noqa: E402


@pytest.fixture(scope="module", params=["crossed", "open", "revolute"])
def strike(request):
    g = fbknee.Gait(gait=2, knee=request.param)
    p = g.initial_guess()
    r = g.evaluate(p)
    heel = [i for i in r["impacts"] if i["name"] == "heel"]
    assert len(heel) == 1
    model = g.model.to_dict()
    cone = heel_strike_cone.landing_cone(model, np.asarray(heel[0]["x"]),
                                         np.asarray(heel[0]["xd_minus"]))
    return g, p, r, heel[0], model, cone


def test_impulses_are_linear_in_the_landing_velocity(strike):
    _, _, _, heel, _, cone = strike
    # the built-in start lands with a real velocity, so this is not 0 = 0
    assert np.linalg.norm(cone.v) > 1e-3
    scale = 1.0 + np.abs(cone.impulses).max()
    assert np.abs(cone.k @ cone.v - cone.impulses).max() <= 1e-9 * scale
    # the gait's own impact record holds the same impulses
    c = heel["contacts"]
    rec = np.concatenate([np.asarray(c[0]["impulse"]), np.asarray(c[1]["impulse"])])
    assert np.abs(rec - cone.impulses).max() <= 1e-10 * scale


def test_the_gait_rows_are_the_cone_half_planes(strike):
    g, p, r, _, model, cone = strike
    names = [n for n, _, _ in g.constraint_names(p)]
    values = dict(zip(names, np.asarray(r["constraints"])))
    mass = fbknee.Model.from_dict(model).total_mass
    length = model["foot"]["length"]
    # gait2.rs scales impulse rows by the mass (CoP rows by mass x foot length)
    scales = [mass, mass, mass * length, mass * length, mass, mass, 1.0]
    for row, s, want in zip(heel_strike_cone.ROWS, scales, cone.row_values):
        got = values[f"heel_impact.{row}"] * s
        assert got == pytest.approx(want, rel=1e-9, abs=1e-12), row
    # and each is the normal applied to the landing velocity
    assert np.allclose(cone.normals @ cone.v, cone.row_values, rtol=1e-9, atol=1e-12)


def test_the_records_cone_agrees_with_the_scripts(strike):
    # Rust (the impact's KKT system solved for unit heel velocities) against this script
    # (two velocity perturbations through Biped.impact)
    g, p, r, _, _, cone = strike
    c = r["heel_strike_cone"]
    np.testing.assert_allclose(c["heel_velocity"], cone.v, rtol=1e-12, atol=1e-14)
    want = np.degrees(np.arctan2(cone.normals[:, 1], cone.normals[:, 0]))
    diff = (np.asarray(c["normal_directions_deg"]) - want + 180.0) % 360.0 - 180.0
    assert np.abs(diff).max() < 1e-6
    assert c["only_at_rest"] == (cone.admissible_fraction() == 0.0)
    assert c["only_at_rest"] == (c["largest_gap_deg"] < 180.0)
    assert "heel_strike_cone" not in fbknee.Gait(gait=1, knee=g.knee).evaluate(
        fbknee.Gait(gait=1, knee=g.knee).initial_guess())
