#!/usr/bin/env python3
"""Replay an optimal gait of `fbknee optimize` in MuJoCo under feed-forward + joint-space PD.

    scripts/mujoco_replay.py RESULT.json [--steps 10] [--kp 200] [--kd 20] [--json OUT]
                             [--bin fbknee] [--workdir DIR] [--gif OUT.gif]

The result is exported with `fbknee export --format mjcf --result RESULT` (the biped, its
initial keyframe and `<stem>.trajectory.csv`, docs/EXPORT.md), loaded in MuJoCo, started in
the keyframe (the step's first sample) and driven for `--steps` steps by, on each of SPEC
§5's six joint variables (ankle `q_foot - q_shin`, the knee motor's variable, hip `q_thigh -
q_trunk`; the exported actuators' own transmissions),

    Gamma = Gamma_ref(t) + Kp (a_ref(t) - a) + Kd (adot_ref(t) - adot),

clamped to SPEC §10's template |Gamma| <= gamma_max - k_w |adot|. `t` is the time since the
last touchdown of the swing foot, the reference is the result's step (positions and
velocities interpolated as cubic Hermite between the samples, torques linearly; impacts
split the samples into one-sided pieces; past the step's end the last sample is held) and
after each touchdown the legs swap roles, as SPEC's cyclic gait does (reference leg 1 = the
stance leg of the step).

Simulation choices (docs/EXPORT.md, "Replay"):
- the PD is the actuators' own affine bias (gain 1, bias `-Kp a - Kd adot`, ctrl =
  `Gamma_ref + Kp a_ref + Kd adot_ref`) so the `implicitfast` integrator treats the damping
  implicitly: the swing ankle has ~3e-3 kg m^2 of inertia, and Kd = 20 makes an explicit
  velocity feedback unstable above dt = 2 I / Kd ~ 0.3 ms; the torque–speed clamp is the
  actuators' force range, updated from the joint speeds before each step;
- timestep 0.1 ms; contacts (sole boxes on the floor) solref = (1 ms, 1): stiff and
  critically damped; the loops' connects solref = (0.2 ms, 1), solimp 0.99 (MuJoCo's
  stiffest safe setting at this step, 2 dt); elliptic friction cones with the model's
  friction; these are command-line options. Stiffer contacts bring MuJoCo's first step
  closer to ours (docs/EXPORT.md has the convergence); these cost about 1 s of wall time
  per simulated step.

Touchdown (the end of a step): once the swing sole has left the floor and half the single
support is over, either the reference's end `T` is reached with the sites the reference
lands on (the swing foot's heel and toe for gait 1's flat landing, its heel for gait 2's
heel strike: those on the floor at the reference's end) within `--touchdown-height` (10 mm)
of the floor (else the last sample is held until they are), or, earlier, the swing sole
carries `--touchdown-force` (50 %) of the weight for `--touchdown-hold` (5 ms). A contact
alone is not a touchdown: the optima touch the floor with the swing heel in mid swing and
with the toe just before landing (SPEC's clearance is 0 m and active there), so MuJoCo sees
grazing contacts (counted). And the optima land softly, the swing foot coming down flat at
about 0.1 m/s, so a millimetre of tracking error would leave a foot that waits for contact
hovering while the robot falls forward: the 10 mm window at `T` switches the reference as
the rigid model's impact does, and MuJoCo's contact completes the landing within a few
milliseconds.

A fall: the hip height or the trunk angle leaves the reference's range widened by
`--hip-band` (0.1 m) / `--trunk-band` (0.35 rad), no touchdown within twice the step's
duration, or a stumble: a step whose length or duration is off the reference's by more
than `--step-band` (50 %); "steps walked" counts the steps before it.

Reported: steps walked, the fall and its time, the tracking error of each joint variable
(RMS, max; reference naming, leg 1 = stance), C_W measured in MuJoCo on each step walked
(the integral of the sum of squared actuator torques over the step, divided by the
ankle-to-ankle step length at touchdown, SPEC §10) against the result's, the loop-closure
residual of the connects and the deepest contact penetration. Exit code 0 whatever the
robot does; 2 for bad input.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def find_binary(given: str | None) -> Path:
    """`--bin`, else `$FBKNEE_BIN`, else the newest of target/{release,debug}/fbknee
    (`$CARGO_TARGET_DIR` or the repository's `target`), else `fbknee` on PATH."""
    if given:
        return Path(given)
    if os.environ.get("FBKNEE_BIN"):
        return Path(os.environ["FBKNEE_BIN"])
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    found = [target / p / "fbknee" for p in ("release", "debug")]
    found = [p for p in found if p.is_file()]
    if found:
        return max(found, key=lambda p: p.stat().st_mtime)
    on_path = shutil.which("fbknee")
    if on_path:
        return Path(on_path)
    raise SystemExit("error: no fbknee binary (build it with `cargo build --release -p fbknee-cli` or pass --bin)")


def swap_leg(name: str) -> str:
    """`hip1` <-> `hip2`, `thigh_bar_b1` <-> `thigh_bar_b2`; root joints unchanged."""
    if name.endswith("1"):
        return name[:-1] + "2"
    if name.endswith("2"):
        return name[:-1] + "1"
    return name


class Reference:
    """The result's step from `<stem>.trajectory.csv`: qpos by cubic Hermite on (qpos,
    qvel), ctrl linear, one-sided at the impacts (rows with equal times)."""

    def __init__(self, path: Path):
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        header, body = rows[0], rows[1:]
        self.t = np.array([float(r[0]) for r in body])
        self.phase = [r[1] for r in body]
        cols = {h: i for i, h in enumerate(header)}
        self.joints = [h[5:] for h in header if h.startswith("qpos:")]
        self.actuators = [h[5:] for h in header if h.startswith("ctrl:")]
        num = np.array([[float(v) for v in r[2:]] for r in body])
        nq = len(self.joints)
        self.qpos = num[:, :nq]
        self.qvel = num[:, nq : 2 * nq]
        self.ctrl = num[:, 2 * nq :]
        assert [cols[f"qpos:{j}"] for j in self.joints] == list(range(2, 2 + nq))
        # the intervals of positive length: [t_k, t_k+1) uses rows k (the later of two rows
        # at an impact's time) and k+1 (the earlier)
        self.pieces = np.array([k for k in range(len(self.t) - 1) if self.t[k + 1] > self.t[k]])
        self.starts = self.t[self.pieces]
        self.duration = float(self.t[-1])
        ds = [t for t, p in zip(self.t, self.phase) if p == "ds"]
        self.duration_ds = float(max(ds)) if ds else 0.0

    def at(self, t: float):
        """(qpos, qvel, ctrl) at time `t` of the step (the last sample past its end)."""
        if t >= self.duration:
            return self.qpos[-1].copy(), self.qvel[-1].copy(), self.ctrl[-1].copy()
        i = int(np.searchsorted(self.starts, max(t, 0.0), side="right")) - 1
        k = int(self.pieces[max(i, 0)])
        t0, t1 = self.t[k], self.t[k + 1]
        h = t1 - t0
        s = min(max((t - t0) / h, 0.0), 1.0)
        p0, p1, v0, v1 = self.qpos[k], self.qpos[k + 1], self.qvel[k], self.qvel[k + 1]
        h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
        q = h00 * p0 + h10 * h * v0 + h01 * p1 + h11 * h * v1
        d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
        qd = (d00 * p0 + d01 * p1) / h + d10 * v0 + d11 * v1
        c = (1 - s) * self.ctrl[k] + s * self.ctrl[k + 1]
        return q, qd, c


@dataclass
class StepReport:
    index: int
    t_start: float
    t_touchdown: float
    duration: float
    length: float
    criterion: float
    #: largest horizontal drift of the stance ankle over the step (m), the landing included
    stance_slip: float
    #: largest |angle| of the stance foot (rad; gait 2's double support rotates it)
    stance_tilt: float
    #: largest |a_ref - a| of the joint variables when the step's reference starts (rad)
    start_error: float
    #: the same for their rates (rad/s): MuJoCo's landing has only begun then, so this is
    #: mostly the rigid impact's velocity jump that the soft contact has yet to make
    start_rate_error: float


@dataclass
class Replay:
    steps: list = field(default_factory=list)
    fell: bool = False
    fall_time: float | None = None
    fall_reason: str | None = None
    sim_time: float = 0.0
    err_sq: np.ndarray | None = None
    err_max: np.ndarray | None = None
    n_err: int = 0
    loop_residual_max: float = 0.0
    penetration_max: float = 0.0
    clamped_fraction: float = 0.0
    grazes: int = 0


def export(binary: Path, result: Path, workdir: Path) -> Path:
    xml = workdir / (result.stem + ".xml")
    p = subprocess.run(
        [str(binary), "export", "--format", "mjcf", "--result", str(result), "--out", str(xml)],
        capture_output=True,
        text=True,
    )
    if p.returncode != 0:
        sys.stderr.write(p.stderr)
        raise SystemExit(2)
    return xml


def configure(mujoco, m, args, gamma_max):
    """The simulation settings of the module's docstring, on the loaded model."""
    m.opt.timestep = args.timestep
    m.opt.integrator = {
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
        "euler": mujoco.mjtIntegrator.mjINT_EULER,
        "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
        "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    }[args.integrator]
    m.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC if args.cone == "elliptic" else mujoco.mjtCone.mjCONE_PYRAMIDAL
    m.opt.iterations = max(m.opt.iterations, 200)
    m.opt.tolerance = 1e-10
    for g in range(m.ngeom):
        if m.geom_contype[g] or m.geom_conaffinity[g]:
            m.geom_solref[g] = [args.contact_timeconst, 1.0]
            m.geom_solimp[g] = [0.95, 0.99, 0.001, 0.5, 2.0]
    for e in range(m.neq):
        m.eq_solref[e] = [args.loop_timeconst, 1.0]
        m.eq_solimp[e] = [0.99, 0.999, 0.001, 0.5, 2.0]
    # PD as the actuators' affine bias: force = ctrl - Kp a - Kd adot, clamped by
    # forcerange (set every step); no clamp on ctrl itself
    m.actuator_gaintype[:] = mujoco.mjtGain.mjGAIN_FIXED
    m.actuator_gainprm[:, :] = 0.0
    m.actuator_gainprm[:, 0] = 1.0
    m.actuator_biastype[:] = mujoco.mjtBias.mjBIAS_AFFINE
    m.actuator_biasprm[:, :] = 0.0
    m.actuator_biasprm[:, 1] = -args.kp
    m.actuator_biasprm[:, 2] = -args.kd
    m.actuator_ctrllimited[:] = 0
    m.actuator_forcelimited[:] = 1
    m.actuator_forcerange[:] = [-gamma_max, gamma_max]


def moment_matrix(mujoco, m, d):
    """The actuators' moment arms (nu x nv): constant here (hinges and fixed tendons), so
    the joint variables are `a = M qpos` (every joint has one qpos and one dof)."""
    mujoco.mj_forward(m, d)
    if d.actuator_moment.shape == (m.nu, m.nv):
        return np.array(d.actuator_moment)
    out = np.zeros((m.nu, m.nv))
    mujoco.mju_sparse2dense(out, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
    return out


def replay(mujoco, xml: Path, ref: Reference, record: dict, model: dict, args, frames=None, trace=None) -> Replay:
    """Runs the replay; `frames` (a list) receives `(model, data, time)` at the GIF's rate,
    `trace` (a list) one row per timestep: time, phase time, parity, joint variables and
    their reference (physical order), the soles' normal forces."""
    m = mujoco.MjModel.from_xml_path(str(xml))
    torque = model["run"]["torque"]
    gamma_max, k_w = float(torque["gamma_max"]), float(torque["k_w"])
    configure(mujoco, m, args, gamma_max)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("initial").id)
    d.time = 0.0
    assert [m.joint(j).name for j in range(m.njnt)] == ref.joints, "CSV and XML joints differ"
    assert [m.actuator(a).name for a in range(m.nu)] == ref.actuators
    assert m.nq == m.nv
    M = moment_matrix(mujoco, m, d)
    jidx = {n: i for i, n in enumerate(ref.joints)}
    aidx = {n: i for i, n in enumerate(ref.actuators)}
    # physical -> reference index maps for the two parities of the step
    jmap = [np.arange(m.nq), np.array([jidx[swap_leg(n)] for n in ref.joints])]
    amap = [np.arange(m.nu), np.array([aidx[swap_leg(n)] for n in ref.actuators])]
    sole = [m.geom(f"foot{s}_sole").id for s in (1, 2)]
    floor = m.geom("floor").id
    ankle = [m.site(f"ankle{s}").id for s in (1, 2)]
    hip_lo, hip_hi = ref.qpos[:, 1].min() - args.hip_band, ref.qpos[:, 1].max() + args.hip_band
    tr_lo, tr_hi = ref.qpos[:, 2].min() - args.trunk_band, ref.qpos[:, 2].max() + args.trunk_band
    loops = [(m.eq_obj1id[e], m.eq_data[e][0:3].copy(), m.eq_obj2id[e], m.eq_data[e][3:6].copy()) for e in range(m.neq)]

    out = Replay(err_sq=np.zeros(m.nu), err_max=np.zeros(m.nu))
    dt = m.opt.timestep
    step, t0, parity = 0, 0.0, 0
    airborne = grazing = False
    grazes = loaded = 0
    work = 0.0
    stance_x0 = None
    slip = tilt = 0.0
    start_error = None
    foot = [m.body(f"foot{s}").id for s in (1, 2)]
    clamped = 0
    n_ctrl = 0
    frame_every = max(1, int(round(1.0 / (args.gif_fps * dt)))) if frames is not None else 0
    # the sites the step lands on: the reference swing foot's heel and toe that are on the
    # floor at its end (both for gait 1's flat landing, the heel for gait 2's heel strike)
    scratch = mujoco.MjData(m)
    scratch.qpos[:] = ref.qpos[-1]
    mujoco.mj_kinematics(m, scratch)
    landing = [[m.site(f"{p}{s}").id for p in ("heel", "toe")] for s in (1, 2)]
    land_sites = [i for i in (0, 1) if scratch.site_xpos[landing[1][i], 2] <= 1e-3]
    if not land_sites:
        raise SystemExit("error: the reference's swing foot is not on the floor at the step's end")
    t_guard = ref.duration_ds + 0.5 * (ref.duration - ref.duration_ds)
    ref_length = float(record["step_length"])
    wrench = np.zeros(6)
    weight = float(np.sum(m.body_mass)) * float(-m.opt.gravity[2])
    touchdown_force = args.touchdown_force * weight
    k = 0
    while step < args.steps:
        mujoco.mj_forward(m, d)
        tau = d.time - t0
        stance, swing = (0, 1) if parity == 0 else (1, 0)
        # contacts of the soles with the floor
        touching = [False, False]
        normal = [0.0, 0.0]
        for i, c in enumerate(d.contact[: d.ncon]):
            pair = {c.geom1, c.geom2}
            if floor in pair:
                mujoco.mj_contactForce(m, d, i, wrench)
                for s in (0, 1):
                    if sole[s] in pair:
                        touching[s] = True
                        normal[s] += float(wrench[0])
                out.penetration_max = max(out.penetration_max, -float(c.dist))
        if stance_x0 is None:
            stance_x0 = float(d.site_xpos[ankle[stance], 0])
        if touching[stance]:
            slip = max(slip, abs(float(d.site_xpos[ankle[stance], 0]) - stance_x0))
        fm = d.xmat[foot[stance]]
        tilt = max(tilt, abs(math.atan2(fm[6], fm[0])))
        if tau > ref.duration_ds and not touching[swing]:
            airborne = True
        if touching[swing] and airborne and not grazing and tau < ref.duration:
            grazing = True
            grazes += 1
        if not touching[swing]:
            grazing = False
        loaded = loaded + 1 if normal[swing] > touchdown_force else 0
        low = all(float(d.site_xpos[landing[swing][i], 2]) <= args.touchdown_height for i in land_sites)
        if airborne and tau >= t_guard and ((low and tau >= ref.duration) or loaded * dt >= args.touchdown_hold):
            length = float(d.site_xpos[ankle[swing], 0] - d.site_xpos[ankle[stance], 0])
            out.steps.append(
                StepReport(
                    step, t0, float(d.time), tau, length, work / length if length > 0 else math.nan,
                    slip, tilt, *start_error,
                )
            )
            step += 1
            t0, parity = float(d.time), 1 - parity
            lo, hi = 1 - args.step_band, 1 + args.step_band
            if not (lo * ref_length <= length <= hi * ref_length and lo * ref.duration <= tau <= hi * ref.duration):
                out.fell, out.fall_time = True, float(d.time)
                out.fall_reason = (
                    f"stumble: step {step - 1} of {length:.3f} m in {tau:.3f} s, outside "
                    f"{100 * args.step_band:.0f} % of the reference's {ref_length:.3f} m in {ref.duration:.3f} s"
                )
                break
            airborne, grazing, work, stance_x0, slip, loaded, tilt = False, False, 0.0, None, 0.0, 0, 0.0
            start_error = None
            continue
        # falls
        hip_z, trunk = float(d.qpos[1]), float(d.qpos[2])
        reason = None
        if not hip_lo <= hip_z <= hip_hi:
            reason = f"hip height {hip_z:.3f} m outside [{hip_lo:.3f}, {hip_hi:.3f}]"
        elif not tr_lo <= trunk <= tr_hi:
            reason = f"trunk angle {trunk:.3f} rad outside [{tr_lo:.3f}, {tr_hi:.3f}]"
        elif tau > 2 * ref.duration:
            reason = f"no touchdown within {2 * ref.duration:.3f} s of the last"
        if reason:
            out.fell, out.fall_time, out.fall_reason = True, float(d.time), reason
            break
        # the reference, mirrored to the physical legs
        q_r, qd_r, c_r = ref.at(tau)
        q_phys, qd_phys = q_r[jmap[parity]], qd_r[jmap[parity]]
        a_ref, ad_ref = M @ q_phys, M @ qd_phys
        ff = c_r[amap[parity]]
        a, ad = d.actuator_length.copy(), d.actuator_velocity.copy()
        if start_error is None:
            start_error = (float(np.max(np.abs(a_ref - a))), float(np.max(np.abs(ad_ref - ad))))
        # tracking error in the reference's naming (leg 1 = stance)
        e = (a_ref - a)[amap[parity]]
        out.err_sq += e**2
        out.err_max = np.maximum(out.err_max, np.abs(e))
        out.n_err += 1
        limit = np.maximum(gamma_max - k_w * np.abs(ad), 0.0)
        m.actuator_forcerange[:, 0] = -limit
        m.actuator_forcerange[:, 1] = limit
        d.ctrl[:] = ff + args.kp * a_ref + args.kd * ad_ref
        for b1, p1, b2, p2 in loops:
            w1 = d.xpos[b1] + d.xmat[b1].reshape(3, 3) @ p1
            w2 = d.xpos[b2] + d.xmat[b2].reshape(3, 3) @ p2
            out.loop_residual_max = max(out.loop_residual_max, float(np.linalg.norm(w1 - w2)))
        if trace is not None:
            trace.append((float(d.time), tau, parity, a, a_ref, ad, ad_ref, list(normal)))
        if frames is not None and k % frame_every == 0:
            frames.append((m, d, float(d.time)))
        mujoco.mj_step(m, d)
        # the torque actually applied over the step (after the clamp)
        f = d.actuator_force
        work += float(f @ f) * dt
        unclamped = np.abs(f) < limit - 1e-9
        clamped += int(np.sum(~unclamped))
        n_ctrl += m.nu
        k += 1
    out.sim_time = float(d.time)
    out.grazes = grazes
    out.clamped_fraction = clamped / max(n_ctrl, 1)
    return out


def render_gif(mujoco, xml: Path, ref: Reference, record, model, args, path: Path):
    """Offscreen frames (MUJOCO_GL=egl or osmesa) of the replay, written with Pillow."""
    from PIL import Image

    m = mujoco.MjModel.from_xml_path(str(xml))
    renderer = mujoco.Renderer(m, 240, 320)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.azimuth, cam.elevation, cam.distance = 90.0, -5.0, 2.6
    images = []

    class Grab(list):
        def append(self, item):
            mm, dd, _ = item
            cam.lookat[:] = [dd.qpos[0], 0.0, 0.6]
            renderer.update_scene(dd, camera=cam)
            images.append(Image.fromarray(renderer.render()))

    replay(mujoco, xml, ref, record, model, args, frames=Grab())
    renderer.close()
    if images:
        images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / args.gif_fps), loop=0)
    return len(images)


def summary(rep: Replay, record: dict, ref: Reference, args) -> dict:
    rms = np.sqrt(rep.err_sq / max(rep.n_err, 1))
    walked = len(rep.steps) - (1 if (rep.fall_reason or "").startswith("stumble") else 0)
    cw = [s.criterion for s in rep.steps[:walked]]
    return {
        "gait": record["gait"],
        "knee": record["knee"],
        "speed_mps": record["speed"],
        "steps_requested": args.steps,
        "steps_walked": walked,
        "fell": rep.fell,
        "fall_time_s": rep.fall_time,
        "fall_reason": rep.fall_reason,
        "simulated_s": rep.sim_time,
        "tracking_rms_rad": dict(zip(ref.actuators, rms.tolist())),
        "tracking_max_rad": dict(zip(ref.actuators, rep.err_max.tolist())),
        "criterion_ours": record["criterion"],
        "step_length_ours": record["step_length"],
        "duration_ours": record["duration"],
        "criterion_mujoco_per_step": cw,
        "criterion_mujoco_first_step": cw[0] if cw else None,
        "criterion_mujoco_mean": float(np.mean(cw)) if cw else None,
        "steps": [s.__dict__ for s in rep.steps],
        "loop_residual_max_m": rep.loop_residual_max,
        "penetration_max_m": rep.penetration_max,
        "torque_clamped_fraction": rep.clamped_fraction,
        "swing_grazes": rep.grazes,
        "settings": {
            "kp": args.kp,
            "kd": args.kd,
            "timestep": args.timestep,
            "integrator": args.integrator,
            "cone": args.cone,
            "contact_solref": [args.contact_timeconst, 1.0],
            "loop_solref": [args.loop_timeconst, 1.0],
            "hip_band_m": args.hip_band,
            "trunk_band_rad": args.trunk_band,
        },
    }


def print_table(s: dict):
    print(f"gait {s['gait']}, {s['knee']} knee, {s['speed_mps'] * 3.6:.3g} km/h: "
          f"{s['steps_walked']}/{s['steps_requested']} steps, "
          + (f"FELL at t = {s['fall_time_s']:.3f} s ({s['fall_reason']})" if s["fell"] else "no fall")
          + f", {s['simulated_s']:.3f} s simulated")
    print(f"  {'joint (leg 1 = stance)':24} {'RMS err (rad)':>14} {'max err (rad)':>14}")
    for name in s["tracking_rms_rad"]:
        print(f"  {name:24} {s['tracking_rms_rad'][name]:14.3e} {s['tracking_max_rad'][name]:14.3e}")
    print(f"  {'step':>4} {'T (s)':>8} {'d (m)':>8} {'C_W MuJoCo':>11} {'slip (m)':>9} {'tilt (rad)':>10} {'start err (rad)':>15}")
    for st in s["steps"]:
        print(f"  {st['index']:4d} {st['duration']:8.4f} {st['length']:8.4f} {st['criterion']:11.2f} {st['stance_slip']:9.2e} {st['stance_tilt']:10.2e} {st['start_error']:15.2e}")
    print(f"  ours: T = {s['duration_ours']:.4f} s, d = {s['step_length_ours']:.4f} m, C_W = {s['criterion_ours']:.2f}")
    if s["criterion_mujoco_mean"] is not None:
        ours = s["criterion_ours"]
        print(f"  C_W MuJoCo: first step {s['criterion_mujoco_first_step']:.2f} "
              f"({s['criterion_mujoco_first_step'] / ours:.3f} x ours), mean over the "
              f"{s['steps_walked']} steps walked {s['criterion_mujoco_mean']:.2f} "
              f"({s['criterion_mujoco_mean'] / ours:.3f} x ours)")
    print(f"  loop closure residual max {s['loop_residual_max_m']:.2e} m, "
          f"deepest contact penetration {s['penetration_max_m']:.2e} m, "
          f"torque at the clamp {100 * s['torque_clamped_fraction']:.2f} % of samples, "
          f"{s['swing_grazes']} grazing swing contacts")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("result", type=Path, help="a result file of `fbknee optimize` (or `fbknee evaluate --out`)")
    p.add_argument("--steps", type=int, default=10)
    p.add_argument("--kp", type=float, default=200.0, help="N m/rad (default 200)")
    p.add_argument("--kd", type=float, default=20.0, help="N m s/rad (default 20)")
    p.add_argument("--timestep", type=float, default=1e-4, help="s (default 1e-4)")
    p.add_argument("--integrator", choices=["implicitfast", "implicit", "euler", "rk4"], default="implicitfast")
    p.add_argument("--cone", choices=["elliptic", "pyramidal"], default="elliptic")
    p.add_argument("--contact-timeconst", type=float, default=1e-3, help="contacts' solref time constant (s)")
    p.add_argument("--loop-timeconst", type=float, default=2e-4, help="the loops' connect solref time constant (s)")
    p.add_argument("--hip-band", type=float, default=0.1, help="m beyond the reference's hip heights that is a fall")
    p.add_argument("--trunk-band", type=float, default=0.35, help="rad beyond the reference's trunk angles that is a fall")
    p.add_argument("--step-band", type=float, default=0.5, help="a step whose length or duration is off the reference's by more than this fraction is a stumble, counted as a fall")
    p.add_argument("--touchdown-height", type=float, default=1e-2, help="m: at the step's end, the landing sites this close to the floor are a touchdown (default 10 mm)")
    p.add_argument("--touchdown-force", type=float, default=0.5, help="swing sole's normal force (fraction of the weight) that, held --touchdown-hold, is a touchdown before the step's end")
    p.add_argument("--touchdown-hold", type=float, default=5e-3, help="s (default 5 ms)")
    p.add_argument("--bin", help="the fbknee binary")
    p.add_argument("--workdir", type=Path, help="where the export goes (default: a temporary folder)")
    p.add_argument("--json", type=Path, help="write the report as JSON")
    p.add_argument("--gif", type=Path, help="render the replay offscreen to a GIF (needs MUJOCO_GL=egl/osmesa, Pillow)")
    p.add_argument("--gif-fps", type=float, default=25.0)
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    if args.steps < 1 or args.timestep <= 0 or args.kp < 0 or args.kd < 0:
        print("error: --steps >= 1, --timestep > 0, --kp and --kd >= 0", file=sys.stderr)
        return 2
    try:
        import mujoco
    except Exception as e:
        print(f"error: mujoco cannot be imported ({e}); pip install mujoco==3.3.7", file=sys.stderr)
        return 2
    try:
        file = json.loads(args.result.read_text())
        model = file["model"]
        # `optimize`'s file holds the record under `result`, `evaluate --out`'s at the top
        record = file["result"]["record"] if "result" in file else file["record"]
    except (OSError, ValueError, KeyError) as e:
        print(f"error: {args.result}: not a result file ({e})", file=sys.stderr)
        return 2
    binary = find_binary(args.bin)
    with tempfile.TemporaryDirectory() as tmp:
        workdir = args.workdir or Path(tmp)
        workdir.mkdir(parents=True, exist_ok=True)
        xml = export(binary, args.result, workdir)
        ref = Reference(xml.with_name(xml.stem + ".trajectory.csv"))
        rep = replay(mujoco, xml, ref, record, model, args)
        s = summary(rep, record, ref, args)
        print_table(s)
        if args.gif:
            n = render_gif(mujoco, xml, ref, record, model, args, args.gif)
            print(f"{args.gif} written ({n} frames)")
    if args.json:
        args.json.write_text(json.dumps(s, indent=1) + "\n")
        print(f"{args.json} written")
    return 0


if __name__ == "__main__":
    sys.exit(main())
