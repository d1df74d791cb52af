"""fbknee.export_mjcf / export_urdf, and the MJCF loaded by MuJoCo (skipped where `mujoco`
does not import): total and body masses and planar inertias, site positions against our
forward kinematics at single-support states, and MuJoCo's inverse dynamics against ours
(docs/EXPORT.md states the agreement).

The inverse-dynamics comparison: `mj_inverse` with MuJoCo's constraints disabled gives
`M(q) qacc + c(q, qvel)` in MuJoCo's coordinates; the loops and the flat stance foot are then
closed rigidly with MuJoCo's own Jacobians (`mj_jac` of the connect points, the sole point and
the foot's rotation) and the actuators' moment arms, and the 13 (9) equations solved for the
six torques, the loop forces and the foot's reaction. MuJoCo's soft equality constraints
(solref/solimp) are left out of this: they would add the constraint model's own residual
forces, which depend on its softness and not on the robot.
"""

import json
import math

import numpy as np
import pytest

import fbknee
from test_biped import random_single_support

KNEES = ["crossed", "open", "revolute"]


def arr(v):
    return np.asarray(v, dtype=np.float64)


def test_export_writes_files(tmp_path):
    for knee in KNEES:
        b = fbknee.Biped.default(knee)
        paths = fbknee.export_mjcf(tmp_path / f"{knee}.xml", model=b.model)
        assert paths == [str(tmp_path / f"{knee}.xml")]
        text = (tmp_path / f"{knee}.xml").read_text()
        assert text.startswith("<mujoco") and text.count("<connect") == (0 if knee == "revolute" else 2)
        paths = fbknee.export_urdf(tmp_path / f"{knee}.urdf", model=b.model)
        assert paths == [str(tmp_path / f"{knee}.urdf"), str(tmp_path / f"{knee}.loops.json")]
        loops = json.loads((tmp_path / f"{knee}.loops.json").read_text())["loops"]
        assert len(loops) == b.n_loop // 2
    with pytest.raises(fbknee.IoError):
        fbknee.export_mjcf(tmp_path / "missing" / "dir" / "x.xml")
    with pytest.raises(fbknee.IoError):
        fbknee.export_mjcf(tmp_path / "x.xml", result=tmp_path / "no_such_result.json")


def qpos_of(b, x):
    """MuJoCo's joint positions of our state `x` (docs/EXPORT.md: the root, then every
    hinge's relative angle q_child - q_parent, in the XML's joint order)."""
    c = dict(zip(b.coordinates, x))
    out = {"root_x": c["x_hip"], "root_z": c["y_hip"], "root_q": c["q_trunk"]}
    for s in "12":
        out[f"hip{s}"] = c[f"q_thigh{s}"] - c["q_trunk"]
        out[f"ankle{s}"] = c[f"q_foot{s}"] - c[f"q_shin{s}"]
        if b.n_loop:
            out[f"thigh_bar_b{s}"] = c[f"q_bc{s}"] - c[f"q_thigh{s}"]
            out[f"bar_b_shin{s}"] = c[f"q_shin{s}"] - c[f"q_bc{s}"]
            out[f"shin_bar_d{s}"] = c[f"q_ad{s}"] - c[f"q_shin{s}"]
        else:
            out[f"knee{s}"] = c[f"q_shin{s}"] - c[f"q_thigh{s}"]
    return out


def single_support_states(b, n, seed):
    """`n` random consistent single-support states (test_biped's generator)."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield random_single_support(b, rng)


@pytest.fixture(scope="module")
def mujoco():
    try:
        import mujoco
    except Exception as e:  # not installed, or a wheel that cannot load here
        pytest.skip(f"mujoco cannot be imported: {e}")
    return mujoco


@pytest.fixture(scope="module")
def loaded(mujoco, tmp_path_factory):
    out = {}
    d = tmp_path_factory.mktemp("mjcf")
    for knee in KNEES:
        b = fbknee.Biped.default(knee)
        fbknee.export_mjcf(d / f"{knee}.xml", model=b.model)
        out[knee] = (b, mujoco.MjModel.from_xml_path(str(d / f"{knee}.xml")))
    return out


def set_state(mujoco, b, m, data, x, xd=None):
    q = qpos_of(b, x)
    qd = qpos_of(b, xd) if xd is not None else None
    for j in range(m.njnt):
        name = m.joint(j).name
        data.qpos[m.jnt_qposadr[j]] = q[name]
        if qd is not None:
            data.qvel[m.jnt_dofadr[j]] = qd[name]


@pytest.mark.parametrize("knee", KNEES)
def test_masses_and_inertias(loaded, knee):
    b, m = loaded[knee]
    d = b.model.to_dict()
    assert math.isclose(float(np.sum(m.body_mass)), b.total_mass, rel_tol=1e-14)
    want = {"trunk": d["trunk"]}
    for s in "12":
        for seg in ["thigh", "shin", "foot"]:
            want[f"{seg}{s}"] = d[seg]
    for name, seg in want.items():
        body = m.body(name)
        assert body.mass[0] == seg["mass"], name
        assert body.inertia[1] == seg["inertia"], name
    if knee != "revolute":
        k = d["knee"]
        for s in "12":
            assert m.body(f"bar_b{s}").mass[0] == k["mass_b"]
            assert math.isclose(m.body(f"bar_d{s}").inertia[1], k["mass_d"] * k["d"] ** 2 / 12)
    assert np.allclose(m.opt.gravity, [0, 0, -d["gravity"]])


@pytest.mark.parametrize("knee", KNEES)
def test_sites_follow_our_kinematics(mujoco, loaded, knee):
    b, m = loaded[knee]
    data = mujoco.MjData(m)
    worst = 0.0
    for x, _, _ in single_support_states(b, 10, 3):
        set_state(mujoco, b, m, data, x)
        mujoco.mj_kinematics(m, data)
        ours = b.points(x)
        for s in "12":
            for name in [f"K_s{s}", f"ankle{s}", f"heel{s}", f"toe{s}", f"K_t{s}", "hip"]:
                p = data.site(name).xpos
                assert p[1] == 0.0
                worst = max(worst, float(np.max(np.abs(p[[0, 2]] - ours[name]))))
    assert worst < 1e-12, worst


def dense_moment(mujoco, m, data):
    """The actuators' moment arms, nu x nv (sparse in MuJoCo 3)."""
    if data.actuator_moment.shape == (m.nu, m.nv):
        return np.array(data.actuator_moment)
    out = np.zeros((m.nu, m.nv))
    mujoco.mju_sparse2dense(out, data.actuator_moment, data.moment_rownnz, data.moment_rowadr, data.moment_colind)
    return out


def jac_point(mujoco, m, data, body, point):
    """Translational Jacobian (x and z rows) of a body-fixed point, and the body's rotation
    row about y (our counter-clockwise angle is about -y)."""
    jp = np.zeros((3, m.nv))
    jr = np.zeros((3, m.nv))
    bid = m.body(body).id
    world = data.xpos[bid] + data.xmat[bid].reshape(3, 3) @ point
    mujoco.mj_jac(m, data, jp, jr, world, bid)
    return jp[[0, 2]], -jr[1]


@pytest.mark.parametrize("knee", KNEES)
def test_inverse_dynamics_agrees_with_ours(mujoco, loaded, knee):
    b, m = loaded[knee]
    d = b.model.to_dict()
    data = mujoco.MjData(m)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    # the connect anchors and their partner points, as MuJoCo resolved them
    loops = []
    for e in range(m.neq):
        b1, b2 = m.eq_obj1id[e], m.eq_obj2id[e]
        loops.append((m.body(b1).name, m.eq_data[e][0:3].copy(), m.body(b2).name, m.eq_data[e][3:6].copy()))
    sole = np.array([0.0, 0.0, -d["foot"]["ankle_height"]])
    worst_tau, worst_gen = 0.0, 0.0
    for x, xd, xdd in single_support_states(b, 20, 11):
        ours = b.inverse_dynamics_single_support(x, xd, xdd)
        set_state(mujoco, b, m, data, x, xd)
        qacc = qpos_of(b, xdd)
        for j in range(m.njnt):
            data.qacc[m.jnt_dofadr[j]] = qacc[m.joint(j).name]
        mujoco.mj_inverse(m, data)
        rows = []
        for b1, p1, b2, p2 in loops:
            j1, _ = jac_point(mujoco, m, data, b1, p1)
            j2, _ = jac_point(mujoco, m, data, b2, p2)
            rows.append(j1 - j2)
        jf, rf = jac_point(mujoco, m, data, "foot1", sole)
        rows += [jf, rf[None, :]]
        moment = dense_moment(mujoco, m, data)
        system = np.hstack([moment.T] + [r.T for r in rows])
        sol = np.linalg.solve(system, data.qfrc_inverse)
        tau = sol[:6]
        worst_tau = max(worst_tau, float(np.max(np.abs(tau - ours["torques"])) / max(1.0, np.max(np.abs(ours["torques"])))))
        # the foot's reaction: world force (x, z) and the couple about y (-our moment)
        reaction = sol[-3:]
        worst_gen = max(worst_gen, float(np.max(np.abs(reaction[:2] - ours["reaction"][:2])) / max(1.0, abs(ours["reaction"][1]))))
    assert worst_tau < 1e-10, worst_tau
    assert worst_gen < 1e-10, worst_gen
