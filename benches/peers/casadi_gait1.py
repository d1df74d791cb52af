"""Gait 1 written in CasADi: the peer a robotics engineer would write instead of ours.

The same NLP as `fbknee.GaitNlp(fbknee.Gait(gait=1, ...))` -- the scaled joint-space chart,
its bounds, `f = C_W / nlp.criterion_scale`, the constraint vector `g(y) <= 0` row for row --
rebuilt from the model's data (`fbknee.Model.to_dict()`) with CasADi symbols, so that
CasADi computes exact first and second derivatives and its bundled IPOPT
(`nlpsol('ipopt')`, exact Hessian of the Lagrangian) solves it. Nothing of fbknee is called
inside the expressions: fbknee provides only the model's numbers, the four-bar's assembly
branch (`FourBar.branch`, a sign chosen once), the chart's scales and bounds and the
objective's scale (`GaitNlp.criterion_scale`, a constant), and the start `nlp.x0`.

The equations (SPEC.md, docs/MODEL.md; the Rust modules named in brackets):

- **Point chains** [dynamics/biped.rs]: every body's CoM, the knee points, ankle, heel, toe
  and sole point as sums of rotated body-fixed offsets from the hip, in the full
  coordinates `x = [q_foot1, q_foot2, q_shin1, q_thigh1, q_thigh2, q_shin2, q_trunk,
  (q_bc1, q_ad1, q_bc2, q_ad2,) x_hip, y_hip]`; the knee loops `A + d v(q_ad) - X_d = 0`.
- **Four-bar knee** [kinematics/fourbar.rs]: closed form in the shin frame (two circles'
  intersection on the model's branch), bar angles `phi_b, phi_d` and K_t against the
  flexion.
- **Chart** [gait/gait1.rs `end_from_chart`, gait/problem.rs]: `y` scaled (angles 0.1 rad,
  velocities 1 rad/s); the end configuration from `q_shin1(T), theta1(T), theta2(T),
  q_trunk(T)` in closed form (stance leg placed from its flat foot, swing ankle on the
  ground at the swing leg's length): no inverse kinematics, so no iteration anywhere.
- **State completion** [dynamics/complete.rs]: the six single-support coordinates give
  `x` in closed form (bars from the knee, hip from the stance ankle at `(0, H_p)`);
  `ẋ, ẍ` by CasADi's forward derivatives of that map (fbknee solves the constraint
  Jacobian for them instead: the same numbers, since the closed form satisfies the
  constraints identically).
- **Inverse dynamics** [dynamics/inverse.rs]: `A ẍ + h = Σ m J^T (J ẍ + J̇ ẋ + g e_y) + I q̈`
  per body, and `[D_Gamma | J_loop^T | J_flat1^T] [Gamma; f_loop; r] = A ẍ + h` solved by
  `casadi.solve` (symbolic elimination, on SX); optionally the reduced model of paper
  Eq. (22) instead (`dynamics="reduced"`: a 6 x 6 system, the reaction from Newton's and
  the angular-momentum balance).
- **Flat-foot impact** [impact.rs]: `[A -J^T; J 0] [ẋ⁺; i] = [A ẋ⁻; 0]` with the loops and
  the swing foot flat, by `casadi.solve`; the legs relabelled (paper Eq. (33)).
- **Splines and criterion** [gait/spline.rs]: clamped cubics through the knots `0, T/2,
  T` (the mid slope by the C² condition), sampled at `n + 1` points; `C_W = (1/d) Σ_k w_k
  Σ_i Gamma_i(t_k)²` with composite Simpson weights.
- **Constraints** [gait/gait1.rs, gait/mod.rs `joint_constraints`], in fbknee's order:
  per sample friction pair, ZMP pair, swing heel and toe clearance (interior samples),
  per leg ankle, knee and hip stops and the transmission factor `mu = |cos(q_thigh -
  q_ad)|`, the torque-speed template (4 rows per motor); then the impact's friction and CoP
  rows, the stance foot's heel and toe leaving upwards, the swing foot approaching.

`Gait1Casadi(knee).check(y)` compares `(C_W, g)` with `GaitNlp.evaluate`; `solver()`
builds CasADi's IPOPT on it (`benches/peers/solvers.py: run_casadi` times and runs it);
`report()` is the agreement table of RESULTS.md.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Optional

import casadi as ca
import numpy as np

import fbknee



def _rot(q, r):
    """`R(q) r = r.x u(q) + r.y v(q)`, with `u(q) = (cos q, sin q)`, `v(q) = (-sin q, cos q)`."""
    c, s = ca.cos(q), ca.sin(q)
    return ca.vertcat(c * r[0] - s * r[1], s * r[0] + c * r[1])


def _u(q):
    return ca.vertcat(ca.cos(q), ca.sin(q))


def _v(q):
    return ca.vertcat(-ca.sin(q), ca.cos(q))


def _perp(a):
    return ca.vertcat(-a[1], a[0])


def _angle_of_v(w):
    """The angle `phi` with `v(phi)` along `w`."""
    return ca.atan2(-w[0], w[1])


@dataclasses.dataclass
class _Body:
    name: str
    mass: float
    inertia: float
    angle: Optional[int]  # coordinate of its absolute angle (None: a point mass)
    com: object  # its CoM as an expression of x


class Gait1Casadi:
    """Gait 1 of one model in CasADi (see the module docstring).

    `model`: an `fbknee.Model` (default: `fbknee.Model.default(knee)`); `speed_kmh` the
    walking speed; `dynamics`: "full" (the n x n system of the full model, as fbknee
    solves it) or "reduced" (paper Eq. (22) on the six independent coordinates, a 6 x 6
    system: a cross-check, slower here because its expressions are differentiated
    through the completion); `mode`: "sx" (one expanded SX graph, CasADi's fastest
    evaluation) or "mx" (an MX graph calling SX functions, the interior samples through
    `Function.map`: smaller, much faster to build, slower to evaluate).

    Attributes after construction: `nlp` (fbknee's `GaitNlp` of the same gait, for the
    start, bounds, scales and the comparison), `y` (the symbols), `f`, `g` and `criterion`
    (CasADi functions of the scaled chart `y`: objective, constraints, `C_W`), `build_s`
    (seconds to build them).
    """

    def __init__(self, knee: str = "crossed", speed_kmh: float = 2.2,
                 model: Optional[fbknee.Model] = None, dynamics: str = "full",
                 mode: str = "sx"):
        t0 = time.perf_counter()
        if mode not in ("sx", "mx"):
            raise ValueError(f"mode: 'sx' or 'mx', not {mode!r}")
        self.mode = mode
        if dynamics not in ("reduced", "full"):
            raise ValueError(f"dynamics: 'reduced' or 'full', not {dynamics!r}")
        self.dynamics = dynamics
        self.model = model if model is not None else fbknee.Model.default(knee)
        self.knee = self.model.knee_kind
        self.speed = speed_kmh / 3.6
        self.nlp = fbknee.GaitNlp(fbknee.Gait(gait=1, model=self.model, speed_kmh=speed_kmh))
        m = self.model.to_dict()
        self.m = m
        self.grav = float(m["gravity"])
        kp = m["knee"]
        self.four_bar = kp["kind"] != "revolute"
        if self.four_bar:
            fb = fbknee.FourBar.from_model(self.model)
            self.kp = dict(a=kp["a"], b=kp["b"], c=kp["c"], d=kp["d"],
                           sc=1.0 if kp["kind"] == "crossed" else -1.0, branch=fb.branch)
        self.n = 13 if self.four_bar else 9
        # Layout (dynamics/biped.rs `Layout::new`).
        bars = ([7, 8], [9, 10]) if self.four_bar else (None, None)
        self.legs = [dict(foot=0, shin=2, thigh=3, bars=bars[0]),
                     dict(foot=1, shin=5, thigh=4, bars=bars[1])]
        self.trunk, self.hip_x, self.hip_y = 6, self.n - 2, self.n - 1
        self.samples = int(m["run"]["samples_single_support"])
        self._actuation = self._actuation_matrix()
        self._perm = self._swap_permutation()
        self._build_functions()
        self.f, self.g = self._build_nlp()
        self.build_s = time.perf_counter() - t0

    # ----- model ------------------------------------------------------------------------

    def _motor_form(self) -> list[float]:
        """The knee motor's joint variable as a linear form in `(q_shin, q_thigh, q_b, q_d)`
        (kinematics/fourbar.rs `motor_form`)."""
        if not self.four_bar:
            return [-1.0, 1.0, 0.0, 0.0]
        crossed = self.m["knee"]["kind"] == "crossed"
        return {
            "shin_b": [-1.0, 0.0, 1.0, 0.0],
            "shin_a": [-1.0, 0.0, 0.0, 1.0],
            "thigh_c": [0.0, -1.0, 1.0, 0.0] if crossed else [0.0, -1.0, 0.0, 1.0],
            "thigh_d": [0.0, -1.0, 0.0, 1.0] if crossed else [0.0, -1.0, 1.0, 0.0],
            "flexion": [-1.0, 1.0, 0.0, 0.0],
        }[self.m["knee"]["motor"]]

    def _actuation_matrix(self) -> np.ndarray:
        """`D_Gamma` (n x 6), columns `[ankle1, ankle2, knee1, hip1, hip2, knee2]`."""
        d = np.zeros((self.n, 6))
        l1, l2 = self.legs
        for col, lc in ((0, l1), (1, l2)):
            d[lc["foot"], col] += 1.0
            d[lc["shin"], col] -= 1.0
        for col, lc in ((3, l1), (4, l2)):
            d[lc["thigh"], col] += 1.0
            d[self.trunk, col] -= 1.0
        form = self._motor_form()
        for col, lc in ((2, l1), (5, l2)):
            d[lc["shin"], col] += form[0]
            d[lc["thigh"], col] += form[1]
            if lc["bars"]:
                d[lc["bars"][0], col] += form[2]
                d[lc["bars"][1], col] += form[3]
        return d

    def _swap_permutation(self) -> list[int]:
        p = list(range(self.n))
        l1, l2 = self.legs
        for key in ("foot", "shin", "thigh"):
            p[l1[key]], p[l2[key]] = l2[key], l1[key]
        if self.four_bar:
            for k in range(2):
                p[l1["bars"][k]], p[l2["bars"][k]] = l2["bars"][k], l1["bars"][k]
        return p

    def chains(self, x):
        """Bodies, named points of each leg and loop residuals as expressions of `x`
        (dynamics/biped.rs `Biped::new`: the tree from the hip)."""
        m = self.m
        f, sh, th, tr = m["foot"], m["shin"], m["thigh"], m["trunk"]
        hip = ca.vertcat(x[self.hip_x], x[self.hip_y])
        bodies, legs, loops = [], [], []
        for i, lc in enumerate(self.legs):
            s = str(i + 1)
            qt, qs, qf = x[lc["thigh"]], x[lc["shin"]], x[lc["foot"]]
            k_t = hip + _rot(qt, (0.0, -th["length"]))
            bodies.append(_Body("thigh" + s, th["mass"], th["inertia"], lc["thigh"],
                                hip + _rot(qt, (0.0, -th["com"]))))
            if self.four_bar:
                k = self.kp
                ib, id_ = lc["bars"]
                x_b = hip + _rot(qt, (-k["sc"] * 0.5 * k["c"], -th["length"]))
                x_d = hip + _rot(qt, (k["sc"] * 0.5 * k["c"], -th["length"]))
                pb = x_b + _rot(x[ib], (0.0, -k["b"]))
                pa = pb + _rot(qs, (-k["a"], 0.0))
                k_s = pb + _rot(qs, (-0.5 * k["a"], 0.0))
                mb, md = m["knee"]["mass_b"], m["knee"]["mass_d"]
                bodies.append(_Body("bar_b" + s, mb, mb * k["b"] ** 2 / 12.0, ib,
                                    x_b + _rot(x[ib], (0.0, -0.5 * k["b"]))))
                bodies.append(_Body("bar_d" + s, md, md * k["d"] ** 2 / 12.0, id_,
                                    pa + _rot(x[id_], (0.0, 0.5 * k["d"]))))
                loops.append(pa + _rot(x[id_], (0.0, k["d"])) - x_d)
            else:
                k_s = k_t
                pm = m["knee"].get("revolute_point_mass", 0.0)
                if pm > 0.0:
                    bodies.append(_Body("knee_mass" + s, pm, 0.0, None, k_t))
            bodies.append(_Body("shin" + s, sh["mass"], sh["inertia"], lc["shin"],
                                k_s + _rot(qs, (0.0, -sh["com"]))))
            ankle = k_s + _rot(qs, (0.0, -sh["length"]))
            bodies.append(_Body("foot" + s, f["mass"], f["inertia"], lc["foot"],
                                ankle + _rot(qf, (f["com_forward"], -f["com_below"]))))
            legs.append(dict(
                ankle=ankle,
                heel=ankle + _rot(qf, (-f["heel_to_ankle"], -f["ankle_height"])),
                toe=ankle + _rot(qf, (f["length"] - f["heel_to_ankle"], -f["ankle_height"])),
                sole=ankle + _rot(qf, (0.0, -f["ankle_height"])),
            ))
        bodies.append(_Body("trunk", tr["mass"], tr["inertia"], self.trunk,
                            hip + _rot(x[self.trunk], (0.0, tr["com"]))))
        return bodies, legs, loops

    @property
    def total_mass(self) -> float:
        x = ca.SX.sym("x", self.n)
        return float(sum(b.mass for b in self.chains(x)[0]))

    def knee_pose(self, theta):
        """`(phi_b, phi_d, K_t)`: bar angles relative to the shin and K_t relative to K_s in
        the shin frame at flexion `theta` (kinematics/fourbar.rs `pose`; revolute: no
        bars, K_t = K_s)."""
        if not self.four_bar:
            return None, None, ca.vertcat(0.0, 0.0)
        k = self.kp
        a, b, c, d, sc = k["a"], k["b"], k["c"], k["d"], k["sc"]
        pa = ca.vertcat(-0.5 * a, 0.0)
        pb = ca.vertcat(0.5 * a, 0.0)
        a_prime = pa - _u(theta) * (c * sc)
        delta = a_prime - pb
        dist = ca.norm_2(delta)
        e = delta / dist
        xx = (dist * dist + b * b - d * d) / (2.0 * dist)
        h2 = b * b - xx * xx
        free = pb + e * xx + _perp(e) * (k["branch"] * ca.sqrt(h2))
        phi_b = _angle_of_v(free - pb)
        phi_d = _angle_of_v(free - a_prime)
        k_t = pb + _v(phi_b) * b + _u(theta) * (0.5 * c * sc)
        return phi_b, phi_d, k_t

    def hip_to_ankle(self, theta):
        """`w(theta)`, hip to ankle in the shin frame (kinematics/leg.rs)."""
        _, _, k_t = self.knee_pose(theta)
        return ca.vertcat(0.0, -self.m["shin"]["length"]) - k_t \
            - _v(theta) * self.m["thigh"]["length"]

    # ----- kinematics and dynamics ------------------------------------------------------

    def complete_positions(self, q):
        """Single support on the flat foot of leg 1 (dynamics/complete.rs): `x` from `q =
        [q_foot2, q_shin1, q_thigh1, q_thigh2, q_shin2, q_trunk]`."""
        l1, l2 = self.legs
        x = [ca.SX(0.0)] * self.n
        for k, i in enumerate([l2["foot"], l1["shin"], l1["thigh"], l2["thigh"], l2["shin"],
                               self.trunk]):
            x[i] = q[k]
        if self.four_bar:
            for lc in self.legs:
                phi_b, phi_d, _ = self.knee_pose(x[lc["thigh"]] - x[lc["shin"]])
                x[lc["bars"][0]] = x[lc["shin"]] + phi_b
                x[lc["bars"][1]] = x[lc["shin"]] + phi_d
        x[l1["foot"]] = ca.SX(0.0)
        x[self.hip_x] = x[self.hip_y] = ca.SX(0.0)
        xv = ca.vertcat(*x)
        ankle = self.chains(xv)[1][0]["ankle"]  # relative to the hip
        hp = self.m["foot"]["ankle_height"]
        x[self.hip_x] = -ankle[0]
        x[self.hip_y] = hp - ankle[1]
        return ca.vertcat(*x)

    def mass_matrix(self, x):
        a = ca.SX.zeros(self.n, self.n)
        for b in self.chains(x)[0]:
            j = ca.jacobian(b.com, x)
            a += b.mass * (j.T @ j)
            if b.angle is not None:
                a[b.angle, b.angle] += b.inertia
        return a

    def generalized_forces(self, x, xd, xdd):
        """`A ẍ + h` without forming `A`: per body `m J^T (J ẍ + J̇ ẋ + g e_y) + I q̈`."""
        f = ca.SX.zeros(self.n)
        g = ca.vertcat(0.0, self.grav)
        for b in self.chains(x)[0]:
            j = ca.jacobian(b.com, x)
            acc = j @ xdd + ca.jacobian(j @ xd, x) @ xd
            f += b.mass * (j.T @ (acc + g))
            if b.angle is not None:
                f[b.angle] += b.inertia * xdd[b.angle]
        return f

    def _flat_jacobian(self, x, leg: int):
        """Rows of a flat contact: the sole point's x and y, the foot angle."""
        sole = self.chains(x)[1][leg]["sole"]
        e = ca.SX.zeros(1, self.n)
        e[0, self.legs[leg]["foot"]] = 1.0
        return ca.vertcat(ca.jacobian(sole, x), e)

    def _loop_jacobian(self, x):
        loops = self.chains(x)[2]
        return ca.jacobian(ca.vertcat(*loops), x) if loops else ca.SX(0, self.n)

    def _reduced_inverse(self, q, qd, qdd, xq, xd, xdd):
        """Single-support inverse dynamics on the six independent coordinates (paper
        Eq. (22)): with `Phi = dx/dq` the loop and contact forces do no virtual work along
        the closed-form `x(q)`, so `Phi^T (A ẍ + h) = Phi^T D_Gamma Gamma`, a 6 x 6 system;
        the flat foot's reaction from the whole robot's Newton and angular-momentum
        balance about the sole point (SPEC §7, Eq. (24))."""
        phi = ca.jacobian(xq, q)
        bodies, legs, _ = self.chains(xq)
        grav = ca.vertcat(0.0, self.grav)
        gen = ca.SX.zeros(6)
        force = ca.SX.zeros(2)
        sole = legs[0]["sole"]
        couple = 0.0
        for b in bodies:
            j = ca.jacobian(b.com, q)
            acc = j @ qdd + ca.jacobian(j @ qd, q) @ qd
            mf = b.mass * (acc + grav)
            gen += j.T @ mf
            force += mf
            r = b.com - sole
            couple += r[0] * mf[1] - r[1] * mf[0]
            if b.angle is not None:
                gen += phi[b.angle, :].T * (b.inertia * xdd[b.angle])
                couple += b.inertia * xdd[b.angle]
        torques = ca.solve((ca.DM(self._actuation.T) @ phi).T, gen)
        #: Single-support inverse dynamics: (q, q̇, q̈) -> (Gamma, [fx, fy, m], x, ẋ).
        return ca.Function("inverse_ss_q", [q, qd, qdd],
                           [torques, ca.vertcat(force, couple), xq, xd])

    def _build_functions(self):
        n, sx = self.n, ca.SX.sym
        q, qd, qdd = sx("q", 6), sx("qd", 6), sx("qdd", 6)
        xq = self.complete_positions(q)
        xd = ca.jtimes(xq, q, qd)
        xdd = ca.jtimes(xq, q, qdd) + ca.jtimes(ca.jtimes(xq, q, qd), q, qd)
        #: Single-support completion: (q, q̇, q̈) -> (x, ẋ, ẍ).
        self.complete = ca.Function("complete_ss", [q, qd, qdd], [xq, xd, xdd])

        x, v, a = sx("x", n), sx("xd", n), sx("xdd", n)
        jl = self._loop_jacobian(x)
        nl = jl.shape[0]
        if self.dynamics == "full":
            system = ca.horzcat(ca.DM(self._actuation), jl.T, self._flat_jacobian(x, 0).T)
            z = ca.solve(system, self.generalized_forces(x, v, a))
            inverse = ca.Function("inverse_ss", [x, v, a], [z[0:6], z[6 + nl:9 + nl]])
            #: Single-support inverse dynamics: (q, q̇, q̈) -> (Gamma, [fx, fy, m], x, ẋ).
            self.inverse = ca.Function("inverse_ss_q", [q, qd, qdd],
                                       [*inverse(xq, xd, xdd), xq, xd])
        else:
            self.inverse = self._reduced_inverse(q, qd, qdd, xq, xd, xdd)

        # Flat-foot impact of leg 2, leg 1 taking off.
        jc = ca.vertcat(jl, self._flat_jacobian(x, 1))
        mc = jc.shape[0]
        am = self.mass_matrix(x)
        kkt = ca.vertcat(ca.horzcat(am, -jc.T), ca.horzcat(jc, ca.SX.zeros(mc, mc)))
        sol = ca.solve(kkt, ca.vertcat(am @ v, ca.SX.zeros(mc)))
        xd_plus = sol[0:n]
        lp = self.chains(x)[1]
        heel1_vy = ca.jtimes(lp[0]["heel"], x, xd_plus)[1]
        toe1_vy = ca.jtimes(lp[0]["toe"], x, xd_plus)[1]
        sole2_vy = ca.jtimes(lp[1]["sole"], x, v)[1]
        #: (x, ẋ⁻) -> (ẋ⁺, impulse [ix, iy, c], heel1 and toe1 vy after, sole2 vy before).
        self.impact = ca.Function("impact_flat", [x, v], [
            xd_plus, sol[n + nl:n + nl + 3], heel1_vy, toe1_vy, sole2_vy])
        #: Swing heel and toe heights.
        self.swing_heights = ca.Function("swing_heights", [x], [
            lp[1]["heel"][1], lp[1]["toe"][1]])

    # ----- the gait ---------------------------------------------------------------------

    def chart_scale(self) -> np.ndarray:
        return np.array([1.0 if n.startswith("qd") else 0.1 for n in self.nlp.chart_names])

    def end_from_chart(self, q_shin1, theta1, theta2, q_trunk):
        """The end configuration (both feet flat) and the step length (gait/gait1.rs)."""
        hp = self.m["foot"]["ankle_height"]
        w1 = self.hip_to_ankle(theta1)
        c, s = ca.cos(q_shin1), ca.sin(q_shin1)
        hip = ca.vertcat(0.0, hp) - ca.vertcat(c * w1[0] - s * w1[1], s * w1[0] + c * w1[1])
        w2 = self.hip_to_ankle(theta2)
        l2 = ca.norm_2(w2)
        h = hip[1] - hp
        ankle2 = hip + ca.vertcat(ca.sqrt(l2 * l2 - h * h), -h)
        raw = _angle_of_v(ankle2 - hip) - _angle_of_v(w2)
        q_shin2 = ca.atan2(ca.sin(raw), ca.cos(raw))  # wrapped into (-pi, pi]
        end = [ca.SX(0.0), q_shin1, q_shin1 + theta1, q_shin2 + theta2, q_shin2, q_trunk]
        return end, ankle2[0]

    def _joint_rows(self, x, torques, speeds) -> list:
        """Joint stops, transmission factor, torque-speed template (gait/mod.rs)."""
        run = self.m["run"]
        lim, tq = run["limits"], run["torque"]
        rows = []
        for lc in self.legs:
            ankle = x[lc["foot"]] - x[lc["shin"]]
            a = math.radians(lim["ankle_deg"])
            th = x[lc["thigh"]] - x[lc["shin"]]
            hip = x[lc["thigh"]] - x[self.trunk]
            rows += [ankle - a, -a - ankle,
                     th - math.radians(lim["knee_max_deg"]), math.radians(lim["knee_min_deg"]) - th,
                     hip - math.radians(lim["hip_max_deg"]), math.radians(lim["hip_min_deg"]) - hip]
            if lc["bars"]:
                rows.append(run["mu_min"] - ca.fabs(ca.cos(x[lc["thigh"]] - x[lc["bars"][1]])))
        gmax, kw = tq["gamma_max"], tq["k_w"]
        for j in range(6):
            for sg, sw in ((1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)):
                rows.append((sg * torques[j] + sw * kw * speeds[j] - gmax) / gmax)
        return rows

    def _sample_function(self, interior: bool) -> ca.Function:
        """One sample: `(q, q̇, q̈)` -> (its constraint rows, `Σ Gamma²`)."""
        run, foot = self.m["run"], self.m["foot"]
        mu, clearance = run["friction"], run["clearance"]
        lp, la = foot["length"], foot["heel_to_ankle"]
        weight = self.total_mass * self.grav
        q, qd, qdd = ca.SX.sym("q", 6), ca.SX.sym("qd", 6), ca.SX.sym("qdd", 6)
        torques, reaction, x, xd = self.inverse(q, qd, qdd)
        speeds = ca.DM(self._actuation.T) @ xd
        fx, fy, mc = reaction[0], reaction[1], reaction[2]
        rows = [(fx - mu * fy) / weight, (-fx - mu * fy) / weight,
                (mc - (lp - la) * fy) / (weight * lp), (-la * fy - mc) / (weight * lp)]
        if interior:
            hy, ty = self.swing_heights(x)
            rows += [clearance - hy, clearance - ty]
        rows += self._joint_rows(x, torques, speeds)
        name = "sample_interior" if interior else "sample_end"
        return ca.Function(name, [q, qd, qdd], [ca.vertcat(*rows), ca.sumsqr(torques)])

    def _head_function(self) -> ca.Function:
        """The chart's end configuration, the impact and the relabelled start: `y` ->
        (knot values `[start, mid, end]` and slopes `[v0, v_mid, vn]` (6 x 3 each), the
        half period `h`, the step length `d`, the impact's rows)."""
        foot, mu = self.m["foot"], self.m["run"]["friction"]
        lp, la = foot["length"], foot["heel_to_ankle"]
        mass = self.total_mass
        y = ca.SX.sym("y", 16)
        z = y * ca.DM(self.chart_scale())
        end, d = self.end_from_chart(z[0], z[1], z[2], z[3])
        mid, vn = [z[4 + i] for i in range(6)], [z[10 + i] for i in range(6)]
        dur = d / self.speed
        # The impact at T and the relabelled start.
        x_pre, xd_pre, _ = self.complete(ca.vertcat(*end), ca.vertcat(*vn), ca.SX.zeros(6))
        xd_plus, imp, h1, t1, approach = self.impact(x_pre, xd_pre)
        perm = self._perm
        x0 = ca.vertcat(*[x_pre[i] for i in perm])
        x0[self.hip_x] -= d
        xd0 = ca.vertcat(*[xd_plus[i] for i in perm])
        l1, l2 = self.legs
        ss = [l2["foot"], l1["shin"], l1["thigh"], l2["thigh"], l2["shin"], self.trunk]
        start = [x0[i] for i in ss]
        v0 = [xd0[i] for i in ss]
        # Clamped cubic splines through 0, T/2, T; C² at T/2.
        h = 0.5 * dur
        v_mid = [(3.0 * ((mid[i] - start[i]) / h + (end[i] - mid[i]) / h) - v0[i] - vn[i]) / 4.0
                 for i in range(6)]
        ix, iy, c = imp[0], imp[1], imp[2]
        impact_rows = [(ix - mu * iy) / mass, (-ix - mu * iy) / mass,
                       (c - (lp - la) * iy) / (mass * lp), (-la * iy - c) / (mass * lp),
                       -h1, -t1, approach]
        knots = ca.horzcat(ca.vertcat(*start), ca.vertcat(*mid), ca.vertcat(*end))
        slopes = ca.horzcat(ca.vertcat(*v0), ca.vertcat(*v_mid), ca.vertcat(*vn))
        return ca.Function("head", [y], [knots, slopes, h, d, ca.vertcat(*impact_rows)])

    def _spline_matrices(self) -> list[np.ndarray]:
        """The cubic Hermite weights of every sample `k` (rows, `(n+1) x 4`) for position,
        velocity and acceleration, acting on `[y_a, h v_a, y_b, h v_b]` of the sample's
        piece: velocity then divided by `h`, acceleration by `h²` (gait/spline.rs; the
        sample at `T/2` lies on the second piece)."""
        n = self.samples
        w = np.zeros((3, n + 1, 4))
        for k in range(n + 1):
            s = 2.0 * k / n - (0 if 2 * k < n else 1)
            s2, s3 = s * s, s * s * s
            w[0, k] = [2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2]
            w[1, k] = [6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s]
            w[2, k] = [12 * s - 6, 6 * s - 4, -12 * s + 6, 6 * s - 2]
        return list(w)

    def _build_nlp(self):
        """`f(y)` and `g(y)`: in `mode` "sx" one expanded SX graph, in "mx" an MX graph of
        the SX functions above with the interior samples `map`ped."""
        n = self.samples
        sym = ca.SX if self.mode == "sx" else ca.MX
        y = sym.sym("y", 16)
        knots, slopes, h, d, impact_rows = self._head_function()(y)
        wpos, wvel, wacc = self._spline_matrices()
        # Per sample [y_a, h v_a, y_b, h v_b] of its piece: 6 x (n + 1) blocks.
        cols = {0: [], 1: [], 2: [], 3: []}
        for k in range(n + 1):
            p = 0 if 2 * k < n else 1
            for j, blk in enumerate((knots[:, p], slopes[:, p] * h,
                                     knots[:, p + 1], slopes[:, p + 1] * h)):
                cols[j].append(blk)
        blocks = [ca.horzcat(*cols[j]) for j in range(4)]

        def combine(wm, scale):
            out = 0
            for j in range(4):
                out += blocks[j] * ca.repmat(ca.DM(wm[:, j]).T, 6, 1)
            return out / scale

        qs, qds, qdds = combine(wpos, 1.0), combine(wvel, h), combine(wacc, h * h)
        f_int, f_end = self._sample_function(True), self._sample_function(False)
        r0, s0 = f_end(qs[:, 0], qds[:, 0], qdds[:, 0])
        rn, sn = f_end(qs[:, n], qds[:, n], qdds[:, n])
        if self.mode == "mx":
            ri, si = f_int.map(n - 1)(qs[:, 1:n], qds[:, 1:n], qdds[:, 1:n])
        else:
            outs = [f_int(qs[:, k], qds[:, k], qdds[:, k]) for k in range(1, n)]
            ri = ca.horzcat(*[o[0] for o in outs])
            si = ca.horzcat(*[o[1] for o in outs])
        simpson = np.array([4.0 if k % 2 else 2.0 for k in range(1, n)])
        integral = (s0 + sn + si @ ca.DM(simpson)) * (2.0 * h / n) / 3.0
        cw = integral / d
        rows = ca.vertcat(r0, ca.vec(ri), rn, impact_rows)
        self.y = y
        self.criterion = ca.Function("C_W", [y], [cw])
        f = ca.Function("f", [y], [cw / self.nlp.criterion_scale])
        g = ca.Function("g", [y], [rows])
        return f, g

    # ----- use --------------------------------------------------------------------------

    def check(self, y: np.ndarray) -> dict:
        """`C_W` and `g` at scaled `y` against `GaitNlp.evaluate`: relative differences
        (`g` relative to `max(1, |g|_inf)` of fbknee's vector)."""
        f_ref, g_ref = self.nlp.evaluate(np.ascontiguousarray(y, dtype=np.float64))
        cw_ref = f_ref * self.nlp.criterion_scale
        cw = float(self.criterion(y))
        g = np.asarray(self.g(y)).ravel()
        if g.shape != g_ref.shape:
            raise AssertionError(f"{g.size} constraint rows, fbknee has {g_ref.size}")
        gd = np.abs(g - g_ref)
        return dict(cw=cw, cw_ref=cw_ref, cw_rel=abs(cw - cw_ref) / abs(cw_ref),
                    g_rel=float(gd.max() / max(1.0, np.abs(g_ref).max())),
                    g_worst=int(gd.argmax()), g_abs=float(gd.max()))

    def solver(self, options: Optional[dict] = None):
        """CasADi's IPOPT on this NLP (exact Hessian of the Lagrangian unless `options`
        say otherwise)."""
        y = self.y
        prob = {"x": y, "f": self.f(y), "g": self.g(y)}
        opts = {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes",
                                               "tol": 1e-6, "constr_viol_tol": 1e-6,
                                               "max_iter": 1000}}
        for k, val in (options or {}).items():
            opts["ipopt"][k] = val
        return ca.nlpsol("gait1", "ipopt", prob, opts)

    def derivatives(self):
        """A CasADi function `y` -> (gradient of `f`, Jacobian of `g`)."""
        y = self.y
        return ca.Function("derivatives", [y], [ca.gradient(self.f(y), y),
                                                ca.jacobian(self.g(y), y)])


def _our_optimum(peer: Gait1Casadi) -> np.ndarray:
    """fbknee's optimum of the same gait in the NLP's scaled variables (`r.chart / scale`,
    the scale checked against the NLP's own map: `solvers.ours_point`)."""
    import solvers

    r = fbknee.optimize(gait=1, model=peer.model, speed_kmh=peer.speed * 3.6, starts=1,
                        derivatives="exact")
    return solvers.ours_point(peer.nlp, r)


def agreement(knee: str, mode: str = "sx") -> list[dict]:
    """The CasADi model against `GaitNlp` at the built-in start and at our optimum: `C_W`,
    the constraint vector, and the exact derivatives of both (gradient of `f`, Jacobian
    of `g`, each difference relative to fbknee's largest entry)."""
    peer = Gait1Casadi(knee, mode=mode)
    names = [n for n, _, _ in peer.nlp.gait.constraint_names(peer.nlp.params(peer.nlp.x0))]
    jac = peer.derivatives()
    out = []
    for point, y in (("start `nlp.x0`", peer.nlp.x0), ("our optimum", _our_optimum(peer))):
        c = peer.check(y)
        grad, jg = (np.asarray(v) for v in jac(y))
        grad0, jg0 = peer.nlp.derivatives(np.ascontiguousarray(y))
        out.append(dict(knee=knee, point=point, rows=len(names), worst=names[c["g_worst"]],
                        grad_rel=float(np.abs(grad.ravel() - grad0).max()
                                       / np.abs(grad0).max()),
                        jac_rel=float(np.abs(jg - jg0).max() / np.abs(jg0).max()), **c))
    return out


def report(knees=("crossed", "revolute", "open"), log=print) -> list[str]:
    """The agreement table of RESULTS.md (`run.py`)."""
    lines = ["| knee | point | C_W (fbknee) | C_W (CasADi) | rel. diff | rows | "
             "max abs. diff of g / max(1, max abs. g) (worst row) | gradient | Jacobian |",
             "|---|---|---:|---:|---:|---:|---|---:|---:|"]
    for knee in knees:
        for a in agreement(knee):
            lines.append(f"| {a['knee']} | {a['point']} | {a['cw_ref']:.12g} | {a['cw']:.12g} "
                         f"| {a['cw_rel']:.1e} | {a['rows']} | {a['g_rel']:.1e} "
                         f"(`{a['worst']}`) | {a['grad_rel']:.1e} | {a['jac_rel']:.1e} |")
            log(lines[-1])
    return lines
