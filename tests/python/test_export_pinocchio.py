"""fbknee.export_urdf loaded by Pinocchio (skipped where `pinocchio` does not import, as on
CI): one position per joint, total mass, the feet and the loop pairs of `.loops.json` under
Pinocchio's forward kinematics, and its RNEA against our `A(x) xdd + h(x, xd)` (the URDF's
joint positions are a constant linear map of our coordinates, so generalized forces map by
its transpose)."""

import json

import numpy as np
import pytest

import fbknee
from test_mujoco import KNEES, qpos_of, single_support_states


@pytest.fixture(scope="module")
def pin():
    try:
        import pinocchio
    except Exception as e:  # not installed, or a wheel that cannot load here
        pytest.skip(f"pinocchio cannot be imported: {e}")
    return pinocchio


@pytest.mark.parametrize("knee", KNEES)
def test_urdf_in_pinocchio(pin, tmp_path, knee):
    b = fbknee.Biped.default(knee)
    urdf, loops_path = fbknee.export_urdf(tmp_path / "biped.urdf", model=b.model)
    m = pin.buildModelFromUrdf(urdf)
    d = m.createData()
    assert m.nq == m.nv == b.n
    assert abs(pin.computeTotalMass(m) - b.total_mass) < 1e-12
    names = [m.names[i] for i in range(1, m.njoints)]
    # qpos = T x, read column by column
    t = np.array([[qpos_of(b, np.eye(b.n)[k])[n] for k in range(b.n)] for n in names])
    loops = json.loads(open(loops_path).read())["loops"]
    assert len(loops) == b.n_loop // 2
    for x, xd, xdd in single_support_states(b, 10, 5):
        q, v, a = t @ x, t @ xd, t @ xdd
        pin.forwardKinematics(m, d, q)
        pin.updateFramePlacements(m, d)
        ours = b.points(x)
        for s in "12":
            p = d.oMf[m.getFrameId(f"foot{s}")].translation
            assert np.max(np.abs(p[[0, 2]] - ours[f"ankle{s}"])) < 1e-12
        for loop in loops:
            p1 = d.oMf[m.getFrameId(loop["link1"])].act(np.array(loop["point1"]))
            p2 = d.oMf[m.getFrameId(loop["link2"])].act(np.array(loop["point2"]))
            assert np.max(np.abs(p1 - p2)) < 1e-12
        tau = pin.rnea(m, d, q, v, a)
        want = b.mass_matrix(x) @ xdd + b.bias_forces(x, xd)
        assert np.max(np.abs(t.T @ tau - want)) < 1e-10 * max(1.0, np.max(np.abs(want)))
