"""Which landing velocities does gait 2's heel strike admit?  (diagnostic, not a test)

At gait 2's heel strike the stance foot stays flat and the swing heel becomes a pivot
(SPEC §8, §9). The impact's constraint rows (SPEC §10: the flat foot's friction pair and
CoP pair, the heel's friction pair, the heel approaching the ground) are all linear in
the heel's pre-impact velocity `v = (vx, vy)`: with the stance foot and the knee loops
already constrained before the impact, the impulses are `i = K v` (`K` from the impact's
KKT system, configuration only), so each row reads `b_k . v <= 0`. This script reads an
`fbknee optimize --gait 2` result file, computes `K` at its heel strike with
`Biped.impact` (by linearity, from two velocity perturbations that keep the loops and
the stance foot closed), prints each row's normal `b_k` and its direction, and whether
any nonzero landing velocity satisfies all of them.

    python benches/peers/heel_strike_cone.py optimize-gait2-crossed.json

At the default model's gait-2 optima (crossed and revolute, 2.2 km/h; 2026-12-18) the
normals positively span the plane: the only admissible landing velocity is zero, so the
optimum touches down at rest, and the seven rows are a degenerate description of
`v = 0` (no direction decreases them all: the Mangasarian-Fromovitz condition fails at
every feasible point nearby, which is why their multipliers reach 1e5-1e6;
benches/peers/RESULTS.md, notes).
"""

from __future__ import annotations

import dataclasses
import json
import sys

import numpy as np

import fbknee


#: The heel-strike rows of gait 2, in gait2.rs's order, with the landing heel's approach.
ROWS = ["flat1_friction+", "flat1_friction-", "flat1_cop_toe", "flat1_cop_heel",
        "heel2_friction+", "heel2_friction-", "heel2_approaches"]


@dataclasses.dataclass
class LandingCone:
    """The heel strike's rows as half-planes `b_k . v <= 0` of the landing velocity `v`."""
    v: np.ndarray          # the swing heel's pre-impact velocity (m/s)
    impulses: np.ndarray   # (ix1, iy1, c1, ix2, iy2) of the impact itself
    k: np.ndarray          # (5, 2): impulses = k v
    normals: np.ndarray    # (7, 2): b_k, rows as in ROWS (up to each row's positive scale)
    row_values: np.ndarray  # (7,): the rows at this impact, b_k . v

    def admissible_fraction(self, step_deg: float = 0.01) -> float:
        """Fraction of landing directions that satisfy every row (0: only v = 0)."""
        phi = np.radians(np.arange(0.0, 360.0, step_deg))
        u = np.stack([np.cos(phi), np.sin(phi)])
        return float(np.all(self.normals @ u <= 0.0, axis=0).mean())


def landing_cone(model: dict, x: np.ndarray, xd_minus: np.ndarray) -> LandingCone:
    """The cone at a heel strike of gait 2 (stance foot 1 flat, heel 2 landing) of the
    biped of `model` (a model dict) at configuration `x` with velocities `xd_minus`."""
    b = fbknee.Biped.from_model(fbknee.Model.from_dict(model))
    after = ["flat1", "heel2"]

    def impulses(xd: np.ndarray) -> np.ndarray:
        c = b.impact(x, xd, after=after, leaving=[])["contacts"]
        return np.concatenate([np.asarray(c[0]["impulse"]), np.asarray(c[1]["impulse"])])

    jl = np.asarray(b.loop_jacobian(x)).reshape(-1, len(x))
    jf, _ = b.contact_jacobian(x, xd_minus, "flat1")
    jh, _ = b.contact_jacobian(x, xd_minus, "heel2")
    j = np.vstack([jl, jf, jh])
    v = jh @ xd_minus
    i0 = impulses(xd_minus)
    k = np.zeros((5, 2))
    for c in range(2):
        # a velocity change that keeps the loops and the stance foot closed and moves
        # the heel by e_c; the impulses are linear in it
        rhs = np.zeros(j.shape[0])
        rhs[jl.shape[0] + 3 + c] = 1.0
        delta = np.linalg.lstsq(j, rhs, rcond=None)[0]
        k[:, c] = impulses(xd_minus + delta) - i0
    mu = model["run"]["friction"]
    foot = model["foot"]
    toe = foot["length"] - foot["heel_to_ankle"]
    hb = foot["heel_to_ankle"]
    a = np.array([
        [1, -mu, 0, 0, 0], [-1, -mu, 0, 0, 0],
        [0, -toe, 1, 0, 0], [0, -hb, -1, 0, 0],
        [0, 0, 0, 1, -mu], [0, 0, 0, -1, -mu],
    ])
    normals = np.vstack([a @ k, [0.0, 1.0]])
    row_values = np.concatenate([a @ i0, [v[1]]])
    return LandingCone(v, i0, k, normals, row_values)


def main(path: str) -> int:
    d = json.load(open(path))
    if d.get("gait") != 2:
        print("not a gait-2 result file", file=sys.stderr)
        return 2
    rec = d["result"]["record"]
    heel = [i for i in rec["impacts"] if "heel" in i["name"]]
    if not heel:
        print("no heel impact in the record", file=sys.stderr)
        return 2
    cone = landing_cone(d["model"], np.asarray(heel[0]["x"]), np.asarray(heel[0]["xd_minus"]))
    print(f"{path}: knee {d['knee']}, C_W {rec['criterion']:.4f}")
    print(f"pre-impact heel velocity {cone.v} m/s; impulses {cone.impulses}")
    print(f"K v - impulses: {cone.k @ cone.v - cone.impulses}")
    for n, bk in zip(ROWS, cone.normals):
        ang = np.degrees(np.arctan2(bk[1], bk[0]))
        print(f"  {n:18s} normal ({bk[0]:+.4f}, {bk[1]:+.4f})  direction {ang:8.2f} deg")
    frac = cone.admissible_fraction()
    if frac > 0:
        print(f"admissible landing directions: {frac * 360:.2f} deg of the circle")
    else:
        print("admissible landing velocities: only v = 0 (the normals positively span the plane)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "optimize-gait2-crossed.json"))
