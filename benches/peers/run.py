"""Peer comparison: SLSQP, IPOPT and our SQP on the same gait NLP; Pinocchio dynamics.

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
        import pinocchio

        v["pinocchio"] = pinocchio.__version__
    except ImportError:
        v["pinocchio"] = "not installed"
    return v


def run_row(gait: int, knee: str, names: list[str], repeats: int, log) -> list[solvers.Run]:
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


def verdict(rows: list[solvers.Run], ours: solvers.Run) -> tuple[str, list[str]]:
    """The goal of a row for one of our runs: >= 5x faster than each peer, to the same
    or a lower C_W, every constraint satisfied."""
    reasons = []
    ok = ours.feasible
    if not ours.feasible:
        reasons.append(f"ours infeasible (max g {ours.max_violation:.1e})")
    for p in rows:
        if p.solver in OURS:
            continue
        ratio = p.wall_s / ours.wall_s
        if ratio < SPEEDUP:
            ok = False
            reasons.append(f"only {ratio:.1f}x faster than {p.solver}")
        else:
            reasons.append(f"{ratio:.1f}x faster than {p.solver}")
        if not p.feasible:
            reasons.append(f"{p.solver} ended infeasible")
        elif not ours.criterion <= p.criterion * (1 + SAME_CW_RTOL):
            ok = False
            reasons.append(f"{p.solver} reached a lower C_W "
                           f"({(ours.criterion / p.criterion - 1) * 100:.3g}% above)")
        elif ours.criterion < p.criterion * (1 - SAME_CW_RTOL):
            reasons.append(f"lower C_W than {p.solver} "
                           f"({(1 - ours.criterion / p.criterion) * 100:.3g}% below)")
        else:
            reasons.append(f"same C_W as {p.solver} (rel. diff "
                           f"{ours.criterion / p.criterion - 1:+.1e})")
    return ("yes" if ok else "no"), reasons


def time_to_target_lines(results: list[list[solvers.Run]]) -> list[str]:
    """Ours against each peer's *own* final C_W: when did our run first hold a feasible
    point at or below it? Median over our runs; the peer's median wall time over it."""
    lines = ["| gait | knee | peer (its C_W, max g) | ours first there: iterate, time (s) "
             "| peer wall (s) | ratio |", "|---|---|---|---:|---:|---:|"]
    for rows in results:
        ours = next((r for r in rows if r.solver == "fbknee SQP"), None)
        if ours is None or ours.trace is None:
            continue
        for p in rows:
            if p.solver in OURS or not np.isfinite(p.criterion):
                continue
            hits = [solvers.time_to(r.trace, p.criterion, SAME_CW_RTOL)
                    for r in (ours.runs or [ours])]
            peer = f"{p.solver} ({p.criterion:.3f}, {p.max_violation:.1e})"
            if any(h is None for h in hits):
                lines.append(f"| {p.gait} | {p.knee} | {peer} | not reached | "
                             f"{p.wall_s:.3f} | – |")
                continue
            t = statistics.median(h[0] for h in hits)
            k = hits[0][1]
            lines.append(f"| {p.gait} | {p.knee} | {peer} | {k}, {t:.3f} | {p.wall_s:.3f} "
                         f"| {p.wall_s / t:.1f}x |")
    return lines


def fmt_int(v) -> str:
    return "–" if v is None else str(v)


def table(results: list[list[solvers.Run]]) -> list[str]:
    lines = ["| gait | knee | solver | wall (s, median of runs) | f evals | derivative evals "
             "| iterations | final C_W | max g(x) | status |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|---|"]
    for rows in results:
        for r in rows:
            d = fmt_int(r.d_evals)
            fail = f" ({r.failed_evals} failed)" if r.failed_evals else ""
            lines.append(
                f"| {r.gait} | {r.knee} | {r.solver} | {r.wall_s:.3f} | {fmt_int(r.f_evals)}{fail}"
                f" | {d} | {fmt_int(r.iterations)} | {r.criterion:.6f} "
                f"| {r.max_violation:.2e} | {r.status} |")
    return lines


def verdict_lines(results: list[list[solvers.Run]]) -> list[str]:
    lines = ["| gait | knee | ours | goal met | why |", "|---|---|---|---|---|"]
    for rows in results:
        if not any(r.solver not in OURS for r in rows):
            continue
        for ours in (r for r in rows if r.solver in OURS):
            v, why = verdict(rows, ours)
            lines.append(f"| {rows[0].gait} | {rows[0].knee} | {ours.solver} | **{v}** "
                         f"| {'; '.join(why)} |")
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
    ap.add_argument("--rows", nargs="*", default=["1:crossed", "1:revolute", "2:crossed",
                                                   "2:revolute"])
    ap.add_argument("--solvers", nargs="*", default=["slsqp", "ipopt", "ours", "ours-default"],
                    choices=sorted(solvers.SOLVERS))
    ap.add_argument("--no-pinocchio", action="store_true")
    ap.add_argument("--extras", action="store_true",
                    help="also polish the peers' gait-2 end points with our SQP and run "
                         "our multistart (printed; the notes of RESULTS.md quote them)")
    ap.add_argument("--pin-calls", type=int, default=1000)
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

    mach, vers = machine(), versions()
    log(f"machine: {mach}\nversions: {vers}")
    results = []
    for spec in a.rows:
        g, k = spec.split(":")
        results.append(run_row(int(g), k, a.solvers, a.repeats, log))
    t = table(results)
    v = verdict_lines(results)
    tt = time_to_target_lines(results)
    log("\n".join(t))
    log("\n".join(v))
    log("\n".join(tt))

    pin_lines: list[str] = []
    if not a.no_pinocchio:
        try:
            import pinocchio_biped
        except ImportError as e:
            pin_lines = [f"Pinocchio comparison skipped: {e}"]
        else:
            pin_lines = pinocchio_biped.report(calls=a.pin_calls, log=log)
        log("\n".join(pin_lines))

    if a.extras:
        log("\n".join(extras(log)))

    if a.no_write:
        return 0
    today = datetime.date.today().isoformat()
    text = [
        "# Peer comparison results",
        "",
        f"Generated by `python benches/peers/run.py` on {today}"
        f" ({a.repeats} run(s) per solver and row, median wall time).",
        "",
        "## Machine and versions",
        "",
        f"- machine: `nproc` = {mach['nproc']}, CPU: {mach['cpu']}, {mach['os']}",
        f"- load average (1, 5, 15 min) at the start: {mach['load']}, at the end: {load()} "
        "(other work may share the two cores; every time below is wall time)",
        "- versions: " + ", ".join(f"{k} {val}" for k, val in vers.items()),
        "",
        "## Gait optimisation at 2.2 km/h: SLSQP, IPOPT and our SQP on the same NLP",
        "",
        "Same NLP for all (`fbknee.GaitNlp`: scaled chart variables, start `nlp.x0`, bounds "
        "`nlp.bounds()`, `g(x) <= 0`). `GaitNlp.gradient`/`jacobian` are central finite "
        "differences computed in Rust, in parallel: the same derivatives our SQP uses. "
        "SLSQP: `maxiter` 500, `ftol` 1e-10. IPOPT: `tol` 1e-6, `constr_viol_tol` 1e-6, "
        "`max_iter` 1000, `hessian_approximation` limited-memory. Ours: "
        "`fbknee.optimize(gait, knee, speed_kmh=2.2, starts=1, at_rest_first=False)` (the "
        "SQP on this NLP throughout), and on gait 2 also `fbknee.optimize`'s default, "
        "`at_rest_first=True` (\"fbknee SQP, at rest first\": the SQP first solves the "
        "problem with the heel landing at rest, keeps that optimum where it is one of this "
        "NLP (status `certified`), else goes on on this NLP (`continued`); its point is "
        "judged on this NLP like the others). `f evals` and "
        "`derivative evals` count distinct points for the peers (the wrapper's count); for "
        "ours `f evals` is the result's `evaluations` (line-search gait evaluations) and "
        "`derivative evals` its `derivative_evaluations` (finite-difference passes: "
        "gradient and Jacobian at one point). `max g(x)` is "
        "`max(nlp.constraints(x))` at the returned point (<= 0 is feasible; we call "
        f"<= {solvers.FEAS_TOL:g} feasible).",
        "",
        *t,
        "",
        "### The goal, per row",
        "",
        f"Goal: ours at least {SPEEDUP:g}x faster (median wall time) than SLSQP and than "
        "IPOPT, to the same or a lower C_W (same = within a relative "
        f"{SAME_CW_RTOL:g}; compared only against peers that ended feasible), with every "
        "constraint satisfied.",
        "",
        *v,
        "",
        "### Time to each peer's result (for reading, not the goal)",
        "",
        "The goal compares whole runs. This table asks a second question: how soon did "
        "our run (the same runs as above) first hold a point that is feasible "
        f"(max g <= {solvers.FEAS_TOL:g}) with a C_W at or below the peer's final one "
        "(feasible or not)? The time charges all of our call's set-up and finishing work "
        "to that iterate (our whole wall time minus the solver's time after it, from the "
        "log's `elapsed_s`); a solver stopped there would not know it had arrived.",
        "",
        *tt,
        "",
    ]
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
