"""Peer comparison: SLSQP, IPOPT, CasADi and our SQP on the same gait NLP; Pinocchio dynamics.

    python benches/peers/run.py                    # everything, writes RESULTS.md
    python benches/peers/run.py --repeats 1 --rows 1:revolute --no-pinocchio --no-write

Each (gait, knee) row runs every solver `--repeats` times (default 3) and keeps the
median wall time (`time.perf_counter` around the solve only; building the NLP is not
timed); the other columns come from the first run (every solver here is deterministic,
which the script checks). See README.md beside this file.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import fbknee  # noqa: E402
import solvers  # noqa: E402

#: Relative tolerance for "the same C_W".
SAME_CW_RTOL = 1e-6
#: Required speed-up against each peer.
SPEEDUP = 5.0
#: RESULTS.md keeps everything from this heading on when it is regenerated.
NOTES_MARK = "## Notes (hand-written)"


def machine() -> dict[str, str]:
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        nproc = subprocess.run(["nproc"], capture_output=True, text=True).stdout.strip()
    except OSError:
        nproc = str(os.cpu_count())
    return {"nproc": nproc, "cpu": cpu, "os": platform.platform(), "load": load()}


def load() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "unknown"


def versions() -> dict[str, str]:
    import scipy

    v = {"python": platform.python_version(), "numpy": np.__version__,
         "scipy": scipy.__version__, "fbknee": fbknee.__version__}
    try:
        import cyipopt

        v["cyipopt"] = cyipopt.__version__
        v["Ipopt"] = ".".join(map(str, cyipopt.IPOPT_VERSION))
    except ImportError:
        v["cyipopt"] = v["Ipopt"] = "not installed"
    try:
        import casadi

        v["casadi"] = casadi.__version__
        libs = sorted(Path(casadi.__file__).parent.glob("libipopt.so.*.*"))
        v["CasADi's Ipopt"] = libs[-1].name.split(".so.")[1] if libs else "unknown"
    except ImportError:
        v["casadi"] = "not installed"
    try:
        import pinocchio

        v["pinocchio"] = pinocchio.__version__
    except ImportError:
        v["pinocchio"] = "not installed"
    return v


def run_row(gait: int, knee: str, names: list[str], repeats: int, log,
            once_above_s: float = float("inf")) -> list[solvers.Run]:
    """Every solver of `names` on one row, `repeats` times (once if its first run took
    longer than `once_above_s`); the first run's figures with the median wall time."""
    out = []
    for name in names:
        runs = []
        for i in range(repeats):
            r = solvers.SOLVERS[name](gait, knee)
            if r is None:  # not applicable to this row
                break
            log(f"  gait {gait} {knee:8s} {r.solver:10s} run {i + 1}: {r.wall_s:8.3f} s  "
                f"C_W {r.criterion:.6f}  max g {r.max_violation:.2e}  {r.status}")
            runs.append(r)
            if r.wall_s > once_above_s:
                break
        if not runs:
            continue
        first = runs[0]
        spread = max(abs(r.criterion - first.criterion) for r in runs)
        if spread > 1e-9 * max(1.0, abs(first.criterion)):
            log(f"  WARNING: {first.solver} not deterministic: C_W spread {spread:.3e}")
        first.wall_s = statistics.median(r.wall_s for r in runs)
        first.runs = runs
        out.append(first)
    return out


#: Our solver's rows: the SQP on the NLP throughout, and `fbknee.optimize`'s default.
OURS = ("fbknee SQP", "fbknee SQP, at rest first")


def is_peer(r: solvers.Run) -> bool:
    """A peer the goal is judged against: not ours, not a finite-difference reference."""
    return r.solver not in OURS and r.derivatives != "fd"


def compare_cw(ours: solvers.Run, p: solvers.Run) -> tuple[bool, str]:
    """Whether ours reached the same or a lower C_W than the peer (any C_W counts against
    an infeasible peer), and how the two compare."""
    if not p.feasible:
        return True, f"{p.solver} infeasible"
    if not ours.criterion <= p.criterion * (1 + SAME_CW_RTOL):
        return False, f"{(ours.criterion / p.criterion - 1) * 100:.3g}% above"
    if ours.criterion < p.criterion * (1 - SAME_CW_RTOL):
        return True, f"{(1 - ours.criterion / p.criterion) * 100:.3g}% below"
    return True, f"same (rel. {ours.criterion / p.criterion - 1:+.1e})"


def goal_lines(results: list[list[solvers.Run]]) -> list[str]:
    """The goal per row, ours against each peer, on two figures: the whole-run ratio (peer
    wall / ours, ours feasible at the same or a lower C_W), and our time to the peer's
    final C_W (when our run first held a feasible point at or below it, from the
    iteration log; the median over our runs)."""
    lines = ["| gait | knee | ours | peer (final C_W, max g) | whole run: peer / ours "
             "| C_W ours vs peer | ours first at the peer's C_W: iterate, time (s) "
             "| peer / that time | goal: whole run | goal: time to the peer's C_W |",
             "|---|---|---|---|---:|---|---:|---:|---|---|"]
    for rows in results:
        for ours in (r for r in rows if r.solver in OURS):
            for p in (r for r in rows if is_peer(r)):
                ratio = p.wall_s / ours.wall_s
                cw_ok, cw_why = compare_cw(ours, p)
                whole = ours.feasible and cw_ok and ratio >= SPEEDUP
                if not ours.feasible:
                    cw_why += f"; ours infeasible ({ours.max_violation:.1e})"
                peer = f"{p.solver} ({p.criterion:.4f}, {p.max_violation:.1e})"
                if ours.trace is None or not np.isfinite(p.criterion):
                    reach, tratio, tgoal = "– (its log is another NLP's)", "–", "–"
                else:
                    hits = [solvers.time_to(r.trace, p.criterion, SAME_CW_RTOL)
                            for r in (ours.runs or [ours])]
                    if any(h is None for h in hits):
                        reach, tratio, tgoal = "not reached", "–", "**no**"
                    else:
                        t = statistics.median(h[0] for h in hits)
                        reach = f"{hits[0][1]}, {t:.3f}"
                        tratio = f"{p.wall_s / t:.1f}x"
                        tgoal = "**yes**" if p.wall_s / t >= SPEEDUP else "**no**"
                lines.append(
                    f"| {p.gait} | {p.knee} | {ours.solver} | {peer} | {ratio:.1f}x | {cw_why} "
                    f"| {reach} | {tratio} | {'**yes**' if whole else '**no**'} | {tgoal} |")
    return lines


def casadi_lines(results: list[list[solvers.Run]]) -> list[str]:
    """Where the CasADi peer's whole run goes (medians over its runs), and its model's
    agreement with `GaitNlp` at the start."""
    lines = ["| knee | CasADi peer | build expressions (s) | nlpsol (s) | solve (s) "
             "| whole run (s) | IPOPT iterations | Hessians | C_W / g vs fbknee at `nlp.x0` |",
             "|---|---|---:|---:|---:|---:|---:|---:|---|"]
    for rows in results:
        for r in rows:
            if r.details is None:
                continue
            runs = r.runs or [r]
            med = {k: statistics.median(x.details[k] for x in runs)
                   for k in ("build", "nlpsol", "solve")}
            d = r.details
            lines.append(f"| {r.knee} | {r.solver} | {med['build']:.3f} | {med['nlpsol']:.3f} "
                         f"| {med['solve']:.3f} | {r.wall_s:.3f} | {r.iterations} "
                         f"| {d['hess_evals']} | {d['cw_rel']:.1e} / {d['g_rel']:.1e} |")
    return lines


def fmt_int(v) -> str:
    return "–" if v is None else str(v)


def table(results: list[list[solvers.Run]]) -> list[str]:
    lines = ["| gait | knee | solver | derivatives | wall (s, median of runs) | runs | f evals "
             "| derivative evals | iterations | final C_W | max g(x) | status |",
             "|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    for rows in results:
        for r in rows:
            d = fmt_int(r.d_evals)
            fail = f" ({r.failed_evals} failed)" if r.failed_evals else ""
            lines.append(
                f"| {r.gait} | {r.knee} | {r.solver} | {r.derivatives} | {r.wall_s:.3f} "
                f"| {len(r.runs) or 1} | {fmt_int(r.f_evals)}{fail} | {d} "
                f"| {fmt_int(r.iterations)} | {r.criterion:.6f} | {r.max_violation:.2e} "
                f"| {r.status} |")
    return lines


def extras(log) -> list[str]:
    """Gait 2 is multimodal: polish the peers' end points with our SQP, and run our
    deterministic multistart (`starts=8`). One run each."""
    import time

    lines = ["| gait | knee | what | status | C_W | max g(x) | wall (s) |",
             "|---|---|---|---|---:|---:|---:|"]

    def ours(g, k, **kw):
        nlp = solvers.make_nlp(g, k)
        t0 = time.perf_counter()
        o = fbknee.optimize(
            gait=g, model=solvers.model_for(k), speed_kmh=2.2, at_rest_first=False, **kw
        )
        dt = time.perf_counter() - t0
        cw, viol = solvers._final(nlp, solvers.ours_point(nlp, o))
        return o, cw, viol, dt

    for g, k, peer in [(2, "revolute", "slsqp"), (2, "crossed", "ipopt")]:
        r = solvers.SOLVERS[peer](g, k)
        o, cw, viol, dt = ours(g, k, start=solvers.make_nlp(g, k).params(r.x), starts=1)
        what = (f"ours started at {r.solver}'s end point (C_W {r.criterion:.3f}, "
                f"max g {r.max_violation:.1e})")
        lines.append(f"| {g} | {k} | {what} | {o.status} | {cw:.3f} | {viol:.1e} | {dt:.2f} |")
        log(lines[-1])
    for g, k in [(1, "crossed"), (1, "revolute"), (2, "crossed"), (2, "revolute")]:
        o, cw, viol, dt = ours(g, k, starts=8)
        each = ", ".join(f"{st['criterion']:.1f}" for st in o.starts)
        lines.append(f"| {g} | {k} | ours, `starts=8` (each start's C_W: {each}) | {o.status} "
                     f"| {cw:.3f} | {viol:.1e} | {dt:.2f} |")
        log(lines[-1])
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--once-above", type=float, default=30.0, metavar="SECONDS",
                    help="run a solver only once on a row where its first run took longer "
                         "(IPOPT's 1000 limited-memory iterations; default 30)")
    ap.add_argument("--rows", nargs="*", default=["1:crossed", "1:revolute", "2:crossed",
                                                   "2:revolute"])
    ap.add_argument("--solvers", nargs="*",
                    default=["slsqp", "slsqp-fd", "ipopt", "casadi", "casadi-mx", "ours",
                             "ours-default"],
                    choices=sorted(solvers.SOLVERS),
                    help="`*-fd`: the peer on finite-difference derivatives (a reference, "
                         "not judged); casadi / casadi-mx: gait 1 only")
    ap.add_argument("--no-pinocchio", action="store_true")
    ap.add_argument("--no-agreement", action="store_true",
                    help="skip the CasADi model's agreement table (three knees)")
    ap.add_argument("--extras", action="store_true",
                    help="also polish the peers' gait-2 end points with our SQP and run "
                         "our multistart (printed; the notes of RESULTS.md quote them)")
    ap.add_argument("--pin-calls", type=int, default=1000)
    ap.add_argument("--pin-builds", nargs="*", default=["dict", "urdf"],
                    choices=["dict", "urdf"],
                    help="Pinocchio models to compare: built from the model dict, and/or "
                         "loaded from fbknee.export_urdf's URDF (both by default; cheap)")
    ap.add_argument("--no-write", action="store_true", help="print only, keep RESULTS.md")
    ap.add_argument("--heel-strike", choices=["impact", "at_rest"], default="impact",
                    help="gait 2's heel-strike rows for every solver (docs/MODEL.md); "
                         "RESULTS.md is written only for the default, impact")
    ap.add_argument("--out", type=Path, default=HERE / "RESULTS.md")
    a = ap.parse_args(argv)
    solvers.HEEL_STRIKE = a.heel_strike
    if a.heel_strike != "impact" and not a.no_write:
        ap.error("--heel-strike at_rest needs --no-write (RESULTS.md holds the impact rows)")

    def log(s):
        print(s, flush=True)

    started = datetime.datetime.now(datetime.timezone.utc)
    mach, vers = machine(), versions()
    log(f"machine: {mach}\nversions: {vers}")
    results = []
    for spec in a.rows:
        g, k = spec.split(":")
        results.append(run_row(int(g), k, a.solvers, a.repeats, log, a.once_above))
    t = table(results)
    v = goal_lines(results)
    cas = casadi_lines(results)
    log("\n".join(t))
    log("\n".join(v))
    log("\n".join(cas))

    agree: list[str] = []
    if not a.no_agreement:
        try:
            import casadi_gait1
        except ImportError as e:
            agree = [f"CasADi agreement skipped: {e}"]
        else:
            agree = casadi_gait1.report(log=log)

    pin_lines: list[str] = []
    if not a.no_pinocchio:
        try:
            import pinocchio_biped
        except ImportError as e:
            pin_lines = [f"Pinocchio comparison skipped: {e}"]
        else:
            pin_lines = pinocchio_biped.report(calls=a.pin_calls, log=log,
                                               builds=tuple(a.pin_builds))
        log("\n".join(pin_lines))

    if a.extras:
        log("\n".join(extras(log)))

    if a.no_write:
        return 0
    ended = datetime.datetime.now(datetime.timezone.utc)
    text = [
        "# Peer comparison results",
        "",
        f"Generated by `python benches/peers/run.py` on {started:%Y-%m-%d}, "
        f"{started:%H:%M}-{ended:%H:%M} UTC ({a.repeats} run(s) per solver and row, median "
        f"wall time; one run where the first took longer than {a.once_above:g} s: the "
        "`runs` column).",
        "",
        "## Machine and versions",
        "",
        f"- machine: `nproc` = {mach['nproc']}, CPU: {mach['cpu']}, {mach['os']}",
        f"- load average (1, 5, 15 min) at the start: {mach['load']}, at the end: {load()} "
        "(other work may share the two cores; every time below is wall time)",
        "- versions: " + ", ".join(f"{k} {val}" for k, val in vers.items()),
        "",
        "## Gait optimisation at 2.2 km/h: SLSQP, IPOPT, CasADi and our SQP on the same NLP",
        "",
        "Same NLP for all (`fbknee.GaitNlp`: scaled chart variables, start `nlp.x0`, bounds "
        "`nlp.bounds()`, `g(x) <= 0`). `GaitNlp.gradient`/`jacobian` are **exact** "
        "(`derivatives=\"exact\"`, the default: forward-mode AD through the Rust kernel, "
        "one dual pass per point): the same derivatives our SQP uses. Rows marked `fd` "
        "give the peer `GaitNlp(gait, derivatives=\"fd\")` instead (central finite "
        "differences computed in Rust, in parallel, as in every earlier run of this file): "
        "a reference, not judged. "
        "SLSQP: `maxiter` 500, `ftol` 1e-10. IPOPT (cyipopt): `tol` 1e-6, `constr_viol_tol` "
        "1e-6, `max_iter` 1000, `hessian_approximation` limited-memory (`GaitNlp` has no "
        "Hessian). **CasADi + IPOPT** (gait 1): the NLP rebuilt in CasADi from the model's "
        "data (`casadi_gait1.py`: chains, four-bar, chart, splines, inverse dynamics, impact "
        "and every constraint row, agreeing with `GaitNlp` to ~1e-12, table below), exact "
        "first and second derivatives by CasADi, solved by CasADi's bundled IPOPT "
        "(`nlpsol('ipopt')`, exact Hessian of the Lagrangian, MUMPS, the same `tol`, "
        "`constr_viol_tol` and `max_iter`), started at `nlp.x0` with `nlp.bounds()`; "
        "(SX): one expanded SX graph; (MX, map): an MX graph calling SX functions, the "
        "interior samples through `Function.map`. Its wall time is the whole run: building "
        "the expressions, `nlpsol` (CasADi builds its derivative functions there) and the "
        "solve. Ours: "
        "`fbknee.optimize(gait, knee, speed_kmh=2.2, starts=1, at_rest_first=False, "
        "derivatives=\"exact\")` (the SQP on this NLP throughout), and on gait 2 also "
        "`fbknee.optimize`'s default, "
        "`at_rest_first=True` (\"fbknee SQP, at rest first\": the SQP first solves the "
        "problem with the heel landing at rest, keeps that optimum where it is one of this "
        "NLP (status `certified`), else goes on on this NLP (`continued`); its point is "
        "judged on this NLP like the others). `f evals` and "
        "`derivative evals` count distinct points for SLSQP and IPOPT (the wrapper's "
        "count), CasADi's constraint and constraint-Jacobian evaluations for the CasADi "
        "peer; for ours `f evals` is the result's `evaluations` (line-search gait "
        "evaluations) and `derivative evals` its `derivative_evaluations` (derivative "
        "passes: gradient and Jacobian at one point). `max g(x)` is "
        "`max(nlp.constraints(x))` at the returned point, recomputed by `GaitNlp` for every "
        f"solver (<= 0 is feasible; we call <= {solvers.FEAS_TOL:g} feasible).",
        "",
        *t,
        "",
        "### The goal, per row",
        "",
        f"Goal: ours at least {SPEEDUP:g}x faster than each peer (exact-derivative rows), "
        "judged on two figures. **Whole run**: the peer's median wall time over ours, ours "
        "feasible at the same or a lower C_W (same = within a relative "
        f"{SAME_CW_RTOL:g}; against an infeasible peer any C_W counts). **Time to the "
        "peer's C_W**: the peer's wall time over the time at which our run (the same runs) "
        f"first held a feasible point (max g <= {solvers.FEAS_TOL:g}) with a C_W at or "
        "below the peer's final one; it charges all of our call's set-up and finishing work "
        "to that iterate (our whole wall time minus the solver's time after it, from the "
        "log's `elapsed_s`); a solver stopped there would not know it had arrived. The "
        "at-rest-first runs' log is of the at-rest NLP, so they have only the first figure.",
        "",
        *v,
        "",
    ]
    if cas[2:]:
        text += ["### The CasADi peer's whole run", "",
                 "Medians over the runs of each stage; `Hessians`: evaluations of the "
                 "Lagrangian's Hessian; the last column compares its C_W and constraint "
                 "vector with `GaitNlp` at the start (relative differences, `g` relative to "
                 "`max(1, max abs. g)`).", "", *cas, ""]
    if agree:
        text += ["## The CasADi model against fbknee", "",
                 "`casadi_gait1.agreement`: the CasADi expressions (SX) against "
                 "`GaitNlp.evaluate` and `GaitNlp.derivatives` at the built-in start and at "
                 "our optimum (`fbknee.optimize(gait=1, knee, 2.2 km/h, starts=1)`), gait 1 "
                 "at 2.2 km/h. Differences relative: C_W to fbknee's C_W, `g` to `max(1, "
                 "max abs. g)`, the gradient of `f` and the Jacobian of `g` (both exact, "
                 "CasADi's and fbknee's own) to fbknee's largest entry.", "", *agree, ""]
    if pin_lines:
        text += ["## Single-support inverse dynamics against Pinocchio", "", *pin_lines, ""]
    # Keep the hand-written discussion (everything from NOTES_MARK on) across re-runs.
    if a.out.exists():
        old = a.out.read_text()
        if NOTES_MARK in old:
            text += [old[old.index(NOTES_MARK):].rstrip(), ""]
    a.out.write_text("\n".join(text))
    log(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
