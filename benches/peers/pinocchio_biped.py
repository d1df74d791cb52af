"""The fbknee biped rebuilt in Pinocchio, and its single-support inverse dynamics.

The planar biped of SPEC §2-§7 is built from an fbknee model *as data*
(`fbknee.Model.default(knee).to_dict()`), from the SPEC's geometry, not from fbknee's
chains: a planar floating base (prismatic X, prismatic Y, then a revolute joint about z
carrying the trunk at the hip), and revolute joints about z for every other body, the tree
running from the hip down each leg:

    revolute knee:  trunk -> thigh (hip) -> shin (K_t = K_s) -> foot (ankle)
    four-bar knee:  trunk -> thigh (hip) -> bar b (at X_b) -> shin (at B) -> foot (ankle)
                                                                         -> bar d (at A)

(X_b is where the 0.035 bar meets the thigh: C for the crossed knee, D for the open one.)
Every body frame is rotated by its absolute angle `q` about z, so a body-fixed offset
`(r_x, r_y)` is `r_x u(q) + r_y v(q)` as in SPEC §1; Pinocchio's joint angles are the
relative angles `q_child - q_parent`. Bodies carry mass, CoM and inertia about the CoM as
in SPEC §2 (the bars as uniform rods, CoM at the midpoint). Gravity is `(0, -g, 0)`.

The knee loops are closed by `pin.RigidConstraintModel` CONTACT_3D constraints between
the free end of the 0.035/0.025 bar hung at A (the `d` bar) and the thigh point it meets
(X_d); the stance foot's flat contact is a CONTACT_6D constraint between foot 1 (at the
sole point below the ankle) and the world. Both are expressed LOCAL_WORLD_ALIGNED, and
only their planar rows are kept (x, y of the points; the angular z row of the foot).

What Pinocchio computes: `tau_p = rnea(q, v, a)` (mass matrix times acceleration plus
Coriolis, centrifugal and gravity terms, in its generalised coordinates) and the
constraint Jacobian `J_p` (`getConstraintsJacobian`). What we do ourselves: fbknee's
coordinates `x` (absolute angles, hip position) and Pinocchio's `q` are related by a
constant matrix, `q = T x`, hence `v = T xd`, `a = T xdd`, and by the chain rule the
generalised forces in `x` are `T^T tau_p`, the constraint Jacobians `J_p T`; `D_Gamma` is
the gradient of the six joint variables of SPEC §5 (ankle `q_foot - q_shin`, hip
`q_thigh - q_trunk`, knee the motor's variable, `alpha = q_bc - q_shin` for the default
`shin_b` place, `theta` for a revolute knee). We then solve the square system

    [D_Gamma | J_loop^T | J_c^T] [Gamma; f_loop; r] = T^T tau_p

(n = 13 or 9 unknowns: 6 torques, 4 or 0 loop forces, 3 reaction components) with a dense
LU (numpy). The torques are independent of how the constraint rows are written; the
multipliers' signs follow the rows (Pinocchio's 3D loop rows are "point 1 - point 2"
velocities, as fbknee's `A + d v(q_ad) - X_d`).

Two builds, one interface (`PinBiped`):

- `PinBiped(model_dict)`, the **dict build** above: the tree written here from the SPEC's
  geometry. `compare` and `build` default to it; `timing` and the gait-sample pytest use it.
- `PinBiped.from_urdf(model)`, the **URDF build** (issue 21 item 5): `fbknee.export_urdf`
  into a temporary directory (or an existing file, `urdf=`), `pin.buildModelFromUrdf`, and
  the loops of `<stem>.loops.json` as the same CONTACT_3D constraints. The URDF's root is
  already planar (`root_x`, `root_z` prismatic, `root_q` revolute about `-y`, docs/EXPORT.md),
  so no root joint is added; its plane is `x-z` (a point `(x, y)` is `(x, 0, y)`) and its
  hinges turn about `-y`, so the planar rows kept are x, z of the points and, for the foot,
  minus the angular y row. `T` is read from the joint names (every joint's position is a
  relative angle, `q_child - q_parent`). Only three things come from the model dict, because
  a URDF does not hold them: gravity, the knee's motor place (`D_Gamma`) and the stance
  contact's point (the sole, `ankle_height` below the ankle). `compare(..., source="urdf")`,
  `compare_builds` and `report` (the peer table of `run.py`, both builds) run it; `tests/python/test_peers_pinocchio.py` checks it
  against the dict build and fbknee.
"""

from __future__ import annotations

import json
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np
import pinocchio as pin

import fbknee

COORDS4 = ["q_foot1", "q_foot2", "q_shin1", "q_thigh1", "q_thigh2", "q_shin2", "q_trunk",
           "q_bc1", "q_ad1", "q_bc2", "q_ad2", "x_hip", "y_hip"]
COORDS_REV = [c for c in COORDS4 if not c.startswith(("q_bc", "q_ad"))]


def _se3(x: float, y: float) -> pin.SE3:
    return pin.SE3(np.eye(3), np.array([x, y, 0.0]))


def _inertia(mass: float, cx: float, cy: float, izz: float) -> pin.Inertia:
    # Planar motion about z only: Ixx, Iyy never enter; give them izz (any value works).
    return pin.Inertia(mass, np.array([cx, cy, 0.0]), np.diag([izz, izz, izz]))


ROOT = ("x_hip", "y_hip", "q_trunk")
# URDF joint name (leg suffix stripped) -> (child coordinate, parent coordinate or None):
# its position is child - parent (docs/EXPORT.md's table). Leg suffix goes on both, except
# on the root's coordinates.
URDF_JOINTS = {
    "root_x": ("x_hip", None), "root_z": ("y_hip", None), "root_q": ("q_trunk", None),
    "hip": ("q_thigh", "q_trunk"), "ankle": ("q_foot", "q_shin"),
    "thigh_bar_b": ("q_bc", "q_thigh"), "bar_b_shin": ("q_shin", "q_bc"),
    "shin_bar_d": ("q_ad", "q_shin"), "knee": ("q_shin", "q_thigh"),
}


def _parent_joint(frame: pin.Frame) -> int:
    return frame.parentJoint if hasattr(frame, "parentJoint") else frame.parent


class PinBiped:
    """The biped of an fbknee model dict in Pinocchio, with the x <-> q map."""

    def __init__(self, model: dict[str, Any]):
        self.spec = model
        kn = model["knee"]
        self.kind = kn["kind"]
        self.four_bar = self.kind in ("crossed", "open")
        self.coords = COORDS4 if self.four_bar else COORDS_REV
        self.n = len(self.coords)
        ix = {c: i for i, c in enumerate(self.coords)}
        self.ix = ix
        foot, shin, thigh, trunk = (model[k] for k in ("foot", "shin", "thigh", "trunk"))

        m = pin.Model()
        m.gravity = pin.Motion(np.array([0.0, -model["gravity"], 0.0]), np.zeros(3))
        self.T = np.zeros((0, self.n))
        rows: list[np.ndarray] = []

        def joint(parent: int, jm, placement: pin.SE3, name: str, child: str,
                  parent_abs: Optional[str]) -> int:
            jid = m.addJoint(parent, jm, placement, name)
            r = np.zeros(self.n)
            r[ix[child]] += 1.0
            if parent_abs is not None:
                r[ix[parent_abs]] -= 1.0
            rows.append(r)
            return jid

        def frame(name: str, jid: int, x: float, y: float) -> None:
            m.addFrame(pin.Frame(name, jid, _se3(x, y), pin.FrameType.OP_FRAME))

        jx = joint(0, pin.JointModelPX(), pin.SE3.Identity(), "base_x", "x_hip", None)
        jy = joint(jx, pin.JointModelPY(), pin.SE3.Identity(), "base_y", "y_hip", None)
        jt = joint(jy, pin.JointModelRZ(), pin.SE3.Identity(), "trunk", "q_trunk", None)
        m.appendBodyToJoint(jt, _inertia(trunk["mass"], 0.0, trunk["com"], trunk["inertia"]),
                            pin.SE3.Identity())
        frame("hip", jt, 0.0, 0.0)
        sc = 1.0 if self.kind == "crossed" else -1.0
        a, b, c, d = kn["a"], kn["b"], kn["c"], kn["d"]
        self.loop_ends: list[tuple[int, pin.SE3, int, pin.SE3]] = []
        self.joint_ids: dict[str, int] = {}
        for leg in (1, 2):
            s = str(leg)
            jth = joint(jt, pin.JointModelRZ(), pin.SE3.Identity(), "hip" + s, "q_thigh" + s,
                        "q_trunk")
            m.appendBodyToJoint(jth, _inertia(thigh["mass"], 0.0, -thigh["com"],
                                              thigh["inertia"]), pin.SE3.Identity())
            frame("K_t" + s, jth, 0.0, -thigh["length"])
            if self.four_bar:
                # bar b hangs from X_b on the thigh; the shin hangs from its end B.
                xb, xd = (-sc * 0.5 * c, -thigh["length"]), (sc * 0.5 * c, -thigh["length"])
                jb = joint(jth, pin.JointModelRZ(), _se3(*xb), "bar_b" + s, "q_bc" + s,
                           "q_thigh" + s)
                m.appendBodyToJoint(jb, _inertia(kn["mass_b"], 0.0, -0.5 * b,
                                                 kn["mass_b"] * b * b / 12.0),
                                    pin.SE3.Identity())
                jsh = joint(jb, pin.JointModelRZ(), _se3(0.0, -b), "knee_motor" + s,
                            "q_shin" + s, "q_bc" + s)
                ks = (-0.5 * a, 0.0)  # shin frame origin at B; K_s = B - (a/2) u
                frame("B" + s, jsh, 0.0, 0.0)
                frame("A" + s, jsh, -a, 0.0)
                frame("C" + s, jth, *(xb if sc > 0 else xd))
                frame("D" + s, jth, *(xd if sc > 0 else xb))
            else:
                jsh = joint(jth, pin.JointModelRZ(), _se3(0.0, -thigh["length"]), "knee" + s,
                            "q_shin" + s, "q_thigh" + s)
                ks = (0.0, 0.0)
                if kn.get("revolute_point_mass", 0.0) > 0.0:
                    m.appendBodyToJoint(jth, _inertia(kn["revolute_point_mass"], 0.0,
                                                      -thigh["length"], 0.0),
                                        pin.SE3.Identity())
            m.appendBodyToJoint(jsh, _inertia(shin["mass"], ks[0], ks[1] - shin["com"],
                                              shin["inertia"]), pin.SE3.Identity())
            frame("K_s" + s, jsh, *ks)
            jf = joint(jsh, pin.JointModelRZ(), _se3(ks[0], ks[1] - shin["length"]),
                       "ankle" + s, "q_foot" + s, "q_shin" + s)
            m.appendBodyToJoint(jf, _inertia(foot["mass"], foot["com_forward"],
                                             -foot["com_below"], foot["inertia"]),
                                pin.SE3.Identity())
            frame("ankle" + s, jf, 0.0, 0.0)
            frame("sole" + s, jf, 0.0, -foot["ankle_height"])
            frame("heel" + s, jf, -foot["heel_to_ankle"], -foot["ankle_height"])
            frame("toe" + s, jf, foot["length"] - foot["heel_to_ankle"], -foot["ankle_height"])
            self.joint_ids.update({"thigh" + s: jth, "shin" + s: jsh, "foot" + s: jf})
            if self.four_bar:
                jd = joint(jsh, pin.JointModelRZ(), _se3(-a, 0.0), "bar_d" + s, "q_ad" + s,
                           "q_shin" + s)
                m.appendBodyToJoint(jd, _inertia(kn["mass_d"], 0.0, 0.5 * d,
                                                 kn["mass_d"] * d * d / 12.0),
                                    pin.SE3.Identity())
                frame("bar_d_end" + s, jd, 0.0, d)
                self.loop_ends.append((jd, _se3(0.0, d), jth, _se3(*xd)))
        assert m.nq == m.nv == self.n, (m.nq, self.n)
        # rows are in joint order; Pinocchio's q index of joint j is idx_q
        T = np.zeros((self.n, self.n))
        for j in range(1, m.njoints):
            T[m.joints[j].idx_q] = rows[j - 1]
        self._finish(m, T, self.loop_ends, self.joint_ids["foot1"],
                     _se3(0.0, -foot["ankle_height"]), plane=(0, 1), angular=(5, 1.0))

    def _finish(self, m: pin.Model, T: np.ndarray, loop_ends, foot_joint: int,
                sole: pin.SE3, plane: tuple[int, int], angular: tuple[int, float]) -> None:
        """Constraints, row selection and `D_Gamma`, shared by both builds. `plane`: the
        two translational rows of the model's plane; `angular`: the rotational row about
        the plane's normal and its sign relative to fbknee's counter-clockwise angle."""
        self.T = T
        self.model = m
        self.data = m.createData()
        # Constraints: the two knee loops (3D points, planar rows) then the stance
        # foot's flat contact (6D, planar rows and the in-plane rotation).
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        cms = [pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, m, j1, p1, j2, p2, lwa)
               for (j1, p1, j2, p2) in loop_ends]
        cms.append(pin.RigidConstraintModel(pin.ContactType.CONTACT_6D, m, foot_joint, sole,
                                            0, pin.SE3.Identity(), lwa))
        self.constraint_models = pin.StdVec_RigidConstraintModel()
        for cm in cms:
            self.constraint_models.append(cm)
        self.constraint_datas = pin.StdVec_RigidConstraintData()
        for cm in cms:
            self.constraint_datas.append(cm.createData())
        sel = []
        for k in range(len(loop_ends)):
            sel += [3 * k + plane[0], 3 * k + plane[1]]
        o = 3 * len(loop_ends)
        self.loop_rows = np.array(sel, dtype=int)
        self.loop_signs = np.ones(len(sel))
        self.contact_rows = np.array([o + plane[0], o + plane[1], o + angular[0]], dtype=int)
        self.contact_signs = np.array([1.0, 1.0, angular[1]])
        self.D = self._actuation(self.spec["knee"].get("motor", "shin_b"))

    # ---------------------------------------------------------------- URDF build

    @classmethod
    def from_urdf(cls, model: Any = None, urdf: Optional[str | Path] = None) -> "PinBiped":
        """The biped from fbknee's URDF export. `model`: an `fbknee.Model` (or its dict),
        the built-in crossed one if None. `urdf`: an exported file to load (its
        `<stem>.loops.json` beside it); if None, `fbknee.export_urdf(..., model=model)`
        writes one into a temporary directory."""
        if model is None:
            model = fbknee.Model.default()
        if isinstance(model, dict):
            model = fbknee.Model.from_dict(model)
        self = cls.__new__(cls)
        self.spec = model.to_dict()
        self.kind = self.spec["knee"]["kind"]
        self.four_bar = self.kind in ("crossed", "open")
        self.coords = COORDS4 if self.four_bar else COORDS_REV
        self.n = len(self.coords)
        self.ix = ix = {c: i for i, c in enumerate(self.coords)}
        if urdf is None:
            with tempfile.TemporaryDirectory() as d:
                path, loops_path = fbknee.export_urdf(Path(d) / "biped.urdf", model=model)
                m = pin.buildModelFromUrdf(path)
                loops = json.loads(Path(loops_path).read_text())["loops"]
        else:
            path = Path(urdf)
            m = pin.buildModelFromUrdf(str(path))
            loops = json.loads(path.with_suffix(".loops.json").read_text())["loops"]
        assert m.nq == m.nv == self.n, (m.nq, self.n)
        m.gravity = pin.Motion(np.array([0.0, 0.0, -self.spec["gravity"]]), np.zeros(3))
        T = np.zeros((self.n, self.n))
        for j in range(1, m.njoints):
            child, parent = URDF_JOINTS[m.names[j].rstrip("12")]
            s = m.names[j][-1] if m.names[j][-1] in "12" else ""
            T[m.joints[j].idx_q, ix[child + (s if child not in ROOT else "")]] += 1.0
            if parent is not None:
                T[m.joints[j].idx_q, ix[parent + (s if parent not in ROOT else "")]] -= 1.0

        def anchor(link: str, point) -> tuple[int, pin.SE3]:
            f = m.frames[m.getFrameId(link, pin.FrameType.BODY)]
            p = pin.SE3(np.eye(3), np.asarray(point, dtype=np.float64))
            return _parent_joint(f), f.placement * p

        self.loop_ends = [(*anchor(lp["link1"], lp["point1"]),
                           *anchor(lp["link2"], lp["point2"])) for lp in loops]
        self.joint_ids = {}
        for s in "12":
            for body in ("thigh", "shin", "foot"):
                self.joint_ids[body + s] = _parent_joint(
                    m.frames[m.getFrameId(body + s, pin.FrameType.BODY)])
        fj, fp = anchor("foot1", [0.0, 0.0, -self.spec["foot"]["ankle_height"]])
        assert fj == self.joint_ids["foot1"]
        self.urdf_links = {f.name: i for i, f in enumerate(m.frames)
                           if f.type == pin.FrameType.BODY}
        self._finish(m, T, self.loop_ends, fj, fp, plane=(0, 2), angular=(4, -1.0))
        return self

    def _actuation(self, motor: str) -> np.ndarray:
        """`D_Gamma` (n x 6): column i is the gradient of joint variable i (SPEC §5)."""
        ix, D = self.ix, np.zeros((self.n, 6))
        crossed = self.kind == "crossed"
        for leg, (ca, ck, ch) in ((1, (0, 2, 3)), (2, (1, 5, 4))):
            s = str(leg)
            D[ix["q_foot" + s], ca] += 1.0
            D[ix["q_shin" + s], ca] -= 1.0
            D[ix["q_thigh" + s], ch] += 1.0
            D[ix["q_trunk"], ch] -= 1.0
            if not self.four_bar or motor == "flexion":
                form = {"q_shin": -1.0, "q_thigh": 1.0}
            else:
                bar_c = "q_bc" if crossed else "q_ad"  # the bar ending at C
                bar_d = "q_ad" if crossed else "q_bc"
                form = {"shin_b": {"q_shin": -1.0, "q_bc": 1.0},
                        "shin_a": {"q_shin": -1.0, "q_ad": 1.0},
                        "thigh_c": {"q_thigh": -1.0, bar_c: 1.0},
                        "thigh_d": {"q_thigh": -1.0, bar_d: 1.0}}[motor]
            for name, w in form.items():
                D[ix[name + s], ck] += w
        return D

    # ---------------------------------------------------------------- Pinocchio part

    def pinocchio_terms(self, x, xd, xdd) -> tuple[np.ndarray, np.ndarray]:
        """What Pinocchio computes: `tau_p = rnea(q, v, a)` and the constraint Jacobian
        (all rows) at `q = T x`, in Pinocchio's coordinates."""
        m, dat = self.model, self.data
        q, v, a = self.T @ x, self.T @ xd, self.T @ xdd
        tau = pin.rnea(m, dat, q, v, a)
        pin.computeJointJacobians(m, dat, q)  # also the joint placements oMi
        # the constraints' placements oMc1, oMc2 (getConstraintsJacobian reads them)
        for cm, cd in zip(self.constraint_models, self.constraint_datas):
            cm.calc(m, dat, cd)
        J = pin.getConstraintsJacobian(m, dat, self.constraint_models, self.constraint_datas)
        return tau, J

    def inverse_dynamics_single_support(self, x, xd, xdd) -> dict[str, Any]:
        """Torques, loop forces and the flat foot's reaction `(fx, fy, m)` (fbknee's rows)."""
        x, xd, xdd = (np.asarray(z, dtype=np.float64) for z in (x, xd, xdd))
        tau, J = self.pinocchio_terms(x, xd, xdd)
        T = self.T
        rhs = T.T @ tau
        jl, jc = self._rows(J)
        z = np.linalg.solve(np.hstack([self.D, jl.T, jc.T]), rhs)
        nl = len(self.loop_rows)
        return {"torques": z[:6], "loop_forces": z[6:6 + nl], "reaction": z[6 + nl:]}

    # ---------------------------------------------------------------- checks

    def mass_matrix(self, x) -> np.ndarray:
        """`T^T M_p T`: the mass matrix in fbknee's coordinates."""
        M = pin.crba(self.model, self.data, self.T @ np.asarray(x, dtype=np.float64))
        M = np.triu(M) + np.triu(M, 1).T
        return self.T.T @ M @ self.T

    def bias_forces(self, x, xd) -> np.ndarray:
        q, v = self.T @ np.asarray(x), self.T @ np.asarray(xd)
        return self.T.T @ pin.nonLinearEffects(self.model, self.data, q, v)

    def points(self, x) -> dict[str, np.ndarray]:
        """Named points in the plane. Dict build: its OP frames. URDF build: the link
        origins under fbknee's point names (hip, ankle, and B, A, the thigh's bar point
        of a four-bar knee, or K_s = K_t of a revolute one) and both ends of each loop."""
        pin.framesForwardKinematics(self.model, self.data, self.T @ np.asarray(x))
        if not hasattr(self, "urdf_links"):
            return {f.name: self.data.oMf[i].translation[:2].copy()
                    for i, f in enumerate(self.model.frames)
                    if f.type == pin.FrameType.OP_FRAME}
        xz = lambda p: np.array([p[0], p[2]])  # noqa: E731
        o = lambda link: xz(self.data.oMf[self.urdf_links[link]].translation)  # noqa: E731
        out = {"hip": o("trunk")}
        x_b, x_d = ("C", "D") if self.kind == "crossed" else ("D", "C")
        for k, s in enumerate("12"):
            out["ankle" + s] = o("foot" + s)
            if self.four_bar:
                out["B" + s] = o("shin" + s)
                out["A" + s] = o("bar_d" + s)
                out[x_b + s] = o("bar_b" + s)
                j1, p1, j2, p2 = self.loop_ends[k]
                out[x_d + s] = xz((self.data.oMi[j2] * p2).translation)
                out["bar_d_end" + s] = xz((self.data.oMi[j1] * p1).translation)
            else:
                out["K_s" + s] = out["K_t" + s] = o("shin" + s)
        return out

    def jacobians(self, x) -> tuple[np.ndarray, np.ndarray]:
        """`(J_loop, J_flat1)` in fbknee's coordinates."""
        _, J = self.pinocchio_terms(np.asarray(x), np.zeros(self.n), np.zeros(self.n))
        return self._rows(J)

    def _rows(self, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The planar rows of Pinocchio's constraint Jacobian, in fbknee's coordinates and
        signs: `(J_loop, J_flat1)`."""
        return ((self.loop_signs[:, None] * J[self.loop_rows]) @ self.T,
                (self.contact_signs[:, None] * J[self.contact_rows]) @ self.T)


def random_state(biped: fbknee.Biped, rng: np.random.Generator):
    """A completed single-support state from random joint-space q, qd, qdd."""
    q = rng.uniform(-0.3, 0.3, 6)
    q[1] = rng.uniform(-0.2, 0.2)
    # keep the knees flexed (shin behind thigh) so the four-bar assembles
    q[2] = rng.uniform(-0.3, 0.1)               # q_shin1
    q[3] = q[2] + rng.uniform(0.05, 0.9)        # q_thigh1
    q[4] = rng.uniform(-0.4, 0.4)               # q_thigh2
    q[5] = q[4] - rng.uniform(0.05, 0.9)        # q_shin2
    qd = rng.uniform(-2.0, 2.0, 6)
    qdd = rng.uniform(-10.0, 10.0, 6)
    return biped.complete_single_support(q, qd, qdd)


def build(b: fbknee.Biped, source: str = "dict") -> PinBiped:
    """The Pinocchio biped of `b`'s model: `source` "dict" (PinBiped) or "urdf"
    (PinBiped.from_urdf, through fbknee.export_urdf)."""
    if source == "dict":
        return PinBiped(b.model.to_dict())
    if source == "urdf":
        return PinBiped.from_urdf(b.model)
    raise ValueError(f"unknown build {source!r}")


def compare(knee: str, samples: int = 20, seed: int = 1,
            source: str = "dict") -> dict[str, float]:
    """Worst absolute differences against fbknee over random completed states."""
    b = fbknee.Biped.default(knee=knee)
    pb = build(b, source)
    rng = np.random.default_rng(seed)
    worst = {"torques": 0.0, "torques_rel": 0.0, "loop_forces": 0.0, "reaction": 0.0,
             "mass_matrix": 0.0, "bias": 0.0, "points": 0.0, "loop_jacobian": 0.0,
             "contact_jacobian": 0.0, "loop_closure": 0.0, "max_torque": 0.0}
    for _ in range(samples):
        x, xd, xdd = random_state(b, rng)
        ours = b.inverse_dynamics_single_support(x, xd, xdd)
        theirs = pb.inverse_dynamics_single_support(x, xd, xdd)
        dt = np.max(np.abs(ours["torques"] - theirs["torques"]))
        worst["torques"] = max(worst["torques"], dt)
        worst["max_torque"] = max(worst["max_torque"], float(np.max(np.abs(ours["torques"]))))
        worst["torques_rel"] = max(worst["torques_rel"],
                                   dt / max(1.0, float(np.max(np.abs(ours["torques"])))))
        if len(ours["loop_forces"]):
            worst["loop_forces"] = max(worst["loop_forces"], float(np.max(np.abs(
                ours["loop_forces"] - theirs["loop_forces"]))))
        worst["reaction"] = max(worst["reaction"],
                                float(np.max(np.abs(ours["reaction"] - theirs["reaction"]))))
        worst["mass_matrix"] = max(worst["mass_matrix"], float(np.max(np.abs(
            b.mass_matrix(x) - pb.mass_matrix(x)))))
        worst["bias"] = max(worst["bias"], float(np.max(np.abs(
            b.bias_forces(x, xd) - pb.bias_forces(x, xd)))))
        pts, ppts = b.points(x), pb.points(x)
        for name, p in ppts.items():
            if name in pts:
                worst["points"] = max(worst["points"], float(np.max(np.abs(pts[name] - p))))
        jl, jc = pb.jacobians(x)
        if b.n_loop:
            worst["loop_jacobian"] = max(worst["loop_jacobian"],
                                         float(np.max(np.abs(b.loop_jacobian(x) - jl))))
        # Pinocchio's own loop-closure error at fbknee's completed state
        for cm, cd in list(zip(pb.constraint_models, pb.constraint_datas))[:-1]:
            cm.calc(pb.model, pb.data, cd)
            worst["loop_closure"] = max(worst["loop_closure"], float(np.max(np.abs(
                cd.contact_placement_error.linear))))
        jcf, _ = b.contact_jacobian(x, xd, "flat1")
        worst["contact_jacobian"] = max(worst["contact_jacobian"],
                                        float(np.max(np.abs(jcf - jc))))
    return worst


def compare_builds(knee: str, samples: int = 20, seed: int = 1) -> dict[str, float]:
    """Worst torque differences (N·m) between the URDF build, the dict build and fbknee
    on the same random completed states."""
    b = fbknee.Biped.default(knee=knee)
    pd, pu = build(b, "dict"), build(b, "urdf")
    rng = np.random.default_rng(seed)
    w = {"urdf_vs_dict": 0.0, "urdf_vs_fbknee": 0.0, "dict_vs_fbknee": 0.0,
         "max_torque": 0.0}
    for _ in range(samples):
        x, xd, xdd = random_state(b, rng)
        ours = b.inverse_dynamics_single_support(x, xd, xdd)["torques"]
        td = pd.inverse_dynamics_single_support(x, xd, xdd)["torques"]
        tu = pu.inverse_dynamics_single_support(x, xd, xdd)["torques"]
        for k, d in (("urdf_vs_dict", tu - td), ("urdf_vs_fbknee", tu - ours),
                     ("dict_vs_fbknee", td - ours), ("max_torque", ours)):
            w[k] = max(w[k], float(np.max(np.abs(d))))
    return w


def _median_time(fn: Callable[[], Any], calls: int) -> float:
    ts = []
    for _ in range(calls):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def timing(knee: str, calls: int = 1000, seed: int = 2) -> dict[str, float]:
    """Median per-call times (s) on one completed state."""
    b = fbknee.Biped.default(knee=knee)
    pb = PinBiped(b.model.to_dict())
    x, xd, xdd = random_state(b, np.random.default_rng(seed))
    for _ in range(20):  # warm up
        pb.inverse_dynamics_single_support(x, xd, xdd)
        b.inverse_dynamics_single_support(x, xd, xdd)
    m, dat = pb.model, pb.data
    q, v, a = pb.T @ x, pb.T @ xd, pb.T @ xdd
    cms, cds = pb.constraint_models, pb.constraint_datas

    def pin_only():
        pin.rnea(m, dat, q, v, a)
        pin.computeJointJacobians(m, dat, q)
        for cm, cd in zip(cms, cds):
            cm.calc(m, dat, cd)
        pin.getConstraintsJacobian(m, dat, cms, cds)

    return {
        "pin_rnea": _median_time(lambda: pin.rnea(m, dat, q, v, a), calls),
        "pin_part": _median_time(pin_only, calls),
        "pin_pipeline": _median_time(lambda: pb.inverse_dynamics_single_support(x, xd, xdd),
                                     calls),
        "fbknee": _median_time(lambda: b.inverse_dynamics_single_support(x, xd, xdd), calls),
    }


def report(calls: int = 1000, log: Callable[[str], None] = print,
           builds: tuple[str, ...] = ("dict", "urdf")) -> list[str]:
    lines = [
        "Pinocchio model built from `fbknee.Model.default(knee).to_dict()` "
        "(`benches/peers/pinocchio_biped.py`, build `dict`): planar floating base "
        "PX-PY-RZ(trunk), "
        "revolute-z joints with relative angles, the knee loops as CONTACT_3D "
        "`RigidConstraintModel`s, the stance foot as a CONTACT_6D one (planar rows kept); "
        "and (build `urdf`) from `fbknee.export_urdf`'s file by `pin.buildModelFromUrdf`, "
        "the loops of its `.loops.json` as the same CONTACT_3D constraints. "
        "Pinocchio computes `rnea` and the constraint Jacobian; we map them to fbknee's "
        "coordinates (`q = T x`, forces `T^T tau`) and solve "
        "`[D_Gamma | J_loop^T | J_c^T] z = T^T tau` with numpy. 20 random completed "
        "single-support states (`Biped.complete_single_support`) per knee; worst absolute "
        "differences against fbknee:",
        "",
        "| knee | build | torques (N·m) | largest torque | loop forces | reaction | A(x) "
        "| h(x, ẋ) | points | J_loop | J_flat1 | loop closure in Pinocchio |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for knee in ("revolute", "crossed", "open"):
        for source in builds:
            w = compare(knee, source=source)
            log(f"  pinocchio {knee} ({source}): {w}")
            lines.append(
                f"| {knee} | {source} | {w['torques']:.1e} | {w['max_torque']:.0f} | "
                f"{w['loop_forces']:.1e} | {w['reaction']:.1e} | {w['mass_matrix']:.1e} | "
                f"{w['bias']:.1e} | {w['points']:.1e} | {w['loop_jacobian']:.1e} | "
                f"{w['contact_jacobian']:.1e} | {w['loop_closure']:.1e} |")
    if {"dict", "urdf"} <= set(builds):
        lines += [
            "",
            "The two builds against each other on the same 20 states per knee (worst "
            "torque difference, N·m):",
            "",
            "| knee | URDF build vs dict build | URDF build vs fbknee | dict build vs fbknee |",
            "|---|---:|---:|---:|",
        ]
        for knee in ("revolute", "crossed", "open"):
            w = compare_builds(knee)
            log(f"  pinocchio builds {knee}: {w}")
            lines.append(f"| {knee} | {w['urdf_vs_dict']:.1e} | {w['urdf_vs_fbknee']:.1e} | "
                         f"{w['dict_vs_fbknee']:.1e} |")
    lines += [
        "",
        f"Time per sample (dict build), median over {calls} calls from Python (µs): "
        "Pinocchio's part = "
        "`rnea` + `computeJointJacobians` + each constraint's `calc` + "
        "`getConstraintsJacobian`; Pinocchio pipeline "
        "= that plus our mapping and numpy solve; fbknee = the whole "
        "`Biped.inverse_dynamics_single_support` call (argument checks, A, h, D_Gamma, "
        "J_loop, J_c, LU, dict of new arrays).",
        "",
        "| knee | Pinocchio rnea only | Pinocchio's part | Pinocchio pipeline | fbknee whole call |",
        "|---|---:|---:|---:|---:|",
    ]
    for knee in ("revolute", "crossed"):
        t = timing(knee, calls)
        log(f"  timing {knee}: {t}")
        lines.append(f"| {knee} | {t['pin_rnea'] * 1e6:.1f} | {t['pin_part'] * 1e6:.1f} | "
                     f"{t['pin_pipeline'] * 1e6:.1f} | {t['fbknee'] * 1e6:.1f} |")
    return lines


if __name__ == "__main__":
    print("\n".join(report()))
