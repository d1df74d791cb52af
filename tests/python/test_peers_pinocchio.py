"""fbknee's single-support inverse dynamics against an independent Pinocchio model of the
same biped (benches/peers/pinocchio_biped.py): the six torques agree to 1e-8 N·m on
random completed states and on the samples of a gait, for the revolute, crossed and open
knees. The same for the Pinocchio model loaded from fbknee's URDF export
(`PinBiped.from_urdf`, the loops from `.loops.json`), which must also give the dict
build's torques. Skipped where Pinocchio (`pip install pin`) is not installed, as on CI."""

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pinocchio")

import fbknee  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benches" / "peers"))
import pinocchio_biped  # noqa: E402

KNEES = ["revolute", "crossed", "open"]
TOL = 1e-8


@pytest.fixture(scope="module", params=KNEES)
def pair(request):
    b = fbknee.Biped.default(knee=request.param)
    return b, pinocchio_biped.PinBiped(b.model.to_dict())


def test_sizes(pair):
    b, pb = pair
    assert pb.n == b.n == pb.model.nv
    assert pb.coords == b.coordinates
    assert len(pb.loop_rows) == b.n_loop
    np.testing.assert_allclose(sum(i.mass for i in pb.model.inertias), b.total_mass,
                               rtol=0, atol=1e-12)
    np.testing.assert_array_equal(pb.D, b.actuation_matrix())


@pytest.mark.parametrize("seed", range(5))
def test_torques_random_states(pair, seed):
    b, pb = pair
    x, xd, xdd = pinocchio_biped.random_state(b, np.random.default_rng(seed))
    ours = b.inverse_dynamics_single_support(x, xd, xdd)
    theirs = pb.inverse_dynamics_single_support(x, xd, xdd)
    np.testing.assert_allclose(theirs["torques"], ours["torques"], rtol=0, atol=TOL)
    np.testing.assert_allclose(theirs["reaction"], ours["reaction"], rtol=0, atol=1e-7)
    np.testing.assert_allclose(theirs["loop_forces"], ours["loop_forces"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(pb.mass_matrix(x), b.mass_matrix(x), rtol=0, atol=1e-12)
    jl, jc = pb.jacobians(x)
    if b.n_loop:
        np.testing.assert_allclose(jl, b.loop_jacobian(x), rtol=0, atol=1e-12)
    np.testing.assert_allclose(jc, b.contact_jacobian(x, xd, "flat1")[0], rtol=0, atol=1e-12)


def test_torques_along_a_gait(pair):
    """The single-support samples of gait 1's built-in start: Pinocchio's torques equal
    the ones the gait evaluation integrates."""
    b, pb = pair
    g = fbknee.Gait(gait=1, knee=b.knee_kind, speed_kmh=2.2)
    e = g.evaluate(g.initial_guess())
    idx = [i for i, p in enumerate(e["phase"]) if p == "ss"]
    for i in idx[:: max(1, len(idx) // 6)]:
        theirs = pb.inverse_dynamics_single_support(e["x"][i], e["xd"][i], e["xdd"][i])
        np.testing.assert_allclose(theirs["torques"], e["torques"][i], rtol=0, atol=TOL)


@pytest.fixture(scope="module", params=KNEES)
def urdf_triple(request):
    b = fbknee.Biped.default(knee=request.param)
    return (b, pinocchio_biped.PinBiped(b.model.to_dict()),
            pinocchio_biped.PinBiped.from_urdf(b.model))


def test_urdf_build_matches_dict_build_and_fbknee(urdf_triple):
    """issue 21 item 5: the peer builds from the exported URDF. Same sizes, mass,
    actuation and coordinate map as the dict build; on the same completed states the same
    torques (and reactions, loop forces, Jacobians) as the dict build and as fbknee."""
    b, pd, pu = urdf_triple
    assert list(pu.model.names)[1:4] == ["root_x", "root_z", "root_q"]  # the URDF's root
    assert pu.n == b.n == pu.model.nv == pu.model.nq
    assert pu.coords == b.coordinates
    assert len(pu.loop_rows) == b.n_loop
    np.testing.assert_allclose(sum(i.mass for i in pu.model.inertias), b.total_mass,
                               rtol=0, atol=1e-12)
    np.testing.assert_array_equal(pu.D, b.actuation_matrix())
    rng = np.random.default_rng(11)
    for _ in range(8):
        x, xd, xdd = pinocchio_biped.random_state(b, rng)
        ours = b.inverse_dynamics_single_support(x, xd, xdd)
        dict_ = pd.inverse_dynamics_single_support(x, xd, xdd)
        urdf = pu.inverse_dynamics_single_support(x, xd, xdd)
        np.testing.assert_allclose(urdf["torques"], dict_["torques"], rtol=0, atol=1e-10)
        np.testing.assert_allclose(urdf["torques"], ours["torques"], rtol=0, atol=TOL)
        np.testing.assert_allclose(urdf["reaction"], ours["reaction"], rtol=0, atol=1e-7)
        np.testing.assert_allclose(urdf["loop_forces"], ours["loop_forces"], rtol=0,
                                   atol=1e-6)
        np.testing.assert_allclose(pu.mass_matrix(x), b.mass_matrix(x), rtol=0, atol=1e-12)
        jl, jc = pu.jacobians(x)
        if b.n_loop:
            np.testing.assert_allclose(jl, b.loop_jacobian(x), rtol=0, atol=1e-12)
        np.testing.assert_allclose(jc, b.contact_jacobian(x, xd, "flat1")[0], rtol=0,
                                   atol=1e-12)
        pts, upts = b.points(x), pu.points(x)
        for name, p in upts.items():
            if name in pts:
                np.testing.assert_allclose(p, pts[name], rtol=0, atol=1e-12)


def test_urdf_build_from_an_exported_file(tmp_path):
    """`from_urdf(urdf=...)` loads a file written beforehand (as by `fbknee export
    --format urdf --out F`), its `.loops.json` beside it."""
    b = fbknee.Biped.default(knee="crossed")
    path, _ = fbknee.export_urdf(tmp_path / "biped.urdf", model=b.model)
    pu = pinocchio_biped.PinBiped.from_urdf(b.model, urdf=path)
    x, xd, xdd = pinocchio_biped.random_state(b, np.random.default_rng(5))
    np.testing.assert_allclose(pu.inverse_dynamics_single_support(x, xd, xdd)["torques"],
                               b.inverse_dynamics_single_support(x, xd, xdd)["torques"],
                               rtol=0, atol=TOL)
