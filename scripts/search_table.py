#!/usr/bin/env python3
"""docs/SEARCH.md's acceptance table (issue 19): per (gait, knee variant, speed), the C_W
of the default `fbknee optimize` (the basin-aware search) against the best of
  - today's default (`--local`: one start for gait 1, four for gait 2),
  - 16 random perturbation starts (`--local --starts 17`: the built-in start and 16
    deterministic perturbations of it),
  - every other knee variant's optimum and the neighbouring speeds' optima (+-0.2 km/h)
    of the same variant, each used as the start of a `--local` run.

Usage: scripts/search_table.py [--bin target/release/fbknee] [--out DIR] [--quick]
Prints one Markdown table row per case (and writes DIR/table.md, DIR/cases.json).
Times are wall seconds of whole processes on this machine (2 cores, shared).
"""

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

VARIANTS = {
    # name: (knee, motor, revolute_point_mass or None)
    "crossed": ("crossed", "shin_b", None),
    "crossed/flexion": ("crossed", "flexion", None),
    "open": ("open", "shin_b", None),
    "open/flexion": ("open", "flexion", None),
    "revolute": ("revolute", "shin_b", 0.0),
    "revolute/matched": ("revolute", "shin_b", "matched"),
}

CASES = [
    (1, "crossed", 1.5), (1, "crossed", 2.2), (1, "crossed", 3.5),
    (1, "open", 1.5), (1, "open", 2.2), (1, "open", 2.9), (1, "open", 3.5),
    (1, "revolute", 2.2), (1, "crossed/flexion", 2.2), (1, "revolute/matched", 2.2),
    (2, "crossed", 2.2), (2, "open", 2.2), (2, "revolute", 2.2),
]


def model_file(exe, out, name):
    """A TOML model of variant `name` (from `fbknee model --print --format json`)."""
    path = out / f"model-{name.replace('/', '-')}.json"
    if path.exists():
        return path
    knee, motor, point = VARIANTS[name]
    text = subprocess.run([exe, "model", "--print", "--format", "json", "--knee", knee],
                          capture_output=True, text=True, check=True).stdout
    m = json.loads(text)
    m["knee"]["motor"] = motor
    if point == "matched":
        m["knee"]["revolute_point_mass"] = m["knee"]["mass_b"] + m["knee"]["mass_d"]
    elif point is not None:
        m["knee"]["revolute_point_mass"] = point
    path.write_text(json.dumps(m))
    return path


def run(exe, out, tag, gait, name, kmh, *extra):
    """One `fbknee optimize`: (C_W if feasible else inf, seconds, result dict)."""
    f = out / f"{tag}.json"
    if not f.exists():
        t0 = time.perf_counter()
        p = subprocess.run([exe, "optimize", "--gait", str(gait), "--model",
                            str(model_file(exe, out, name)), "--speed", f"{kmh}km/h",
                            "--out", str(f), *map(str, extra)],
                           capture_output=True, text=True)
        dt = time.perf_counter() - t0
        if not f.exists():
            print(f"{tag}: no result ({p.returncode}): {p.stderr[-300:]}", file=sys.stderr)
            return float("inf"), dt, None
        r = json.loads(f.read_text())
        r["_seconds"] = dt
        f.write_text(json.dumps(r))
    r = json.loads(f.read_text())
    res = r["result"]
    cw = res["criterion"] if res.get("feasible") else float("inf")
    return cw, r["_seconds"], r


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default="target/release/fbknee")
    ap.add_argument("--out", default="target/search_table")
    ap.add_argument("--quick", action="store_true", help="gait 1 cases only")
    a = ap.parse_args()
    exe = str(Path(a.bin).resolve())
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    header = ("| gait | knee | km/h | default search | today's default | 16 perturbations "
              "| best other start (which) | default vs best of the three | basins: C_W x reached "
              "| certificate | t search / t default (s) |")
    print(header)
    print("|" + "---|" * 11)
    for gait, name, kmh in CASES:
        if a.quick and gait == 2:
            continue
        key = f"g{gait}-{name.replace('/', '-')}-{kmh}"
        local, t_local, _ = run(exe, out, f"{key}-local", gait, name, kmh, "--local")
        many, _, _ = run(exe, out, f"{key}-local17", gait, name, kmh, "--local",
                         "--starts", "17")
        others = []
        for other in VARIANTS:
            if other == name:
                continue
            _, _, r = run(exe, out, f"g{gait}-{other.replace('/', '-')}-{kmh}-local",
                          gait, other, kmh, "--local")
            if r is not None:
                others.append((other, r))
        for dv in (-0.2, 0.2):
            v = round(kmh + dv, 6)
            _, _, r = run(exe, out, f"g{gait}-{name.replace('/', '-')}-{v}-local", gait,
                          name, v, "--local")
            if r is not None:
                others.append((f"{v} km/h", r))
        best_other, which = float("inf"), "-"
        for label, r in others:
            src = out / f"{key}-from-{label.replace('/', '-').replace(' ', '')}.json"
            if not src.exists():
                src.write_text(json.dumps(r))
            cw, _, _ = run(exe, out, f"{key}-start-{label.replace('/', '-').replace(' ', '')}",
                           gait, name, kmh, "--local", "--start", src)
            if cw < best_other:
                best_other, which = cw, label
        default, t_search, rs = run(exe, out, f"{key}-search", gait, name, kmh)
        best_ref = min(local, many, best_other)
        basins, cert = "-", "-"
        if rs is not None and rs.get("search"):
            s = rs["search"]
            basins = "; ".join(
                f"{b['criterion']:.2f}{'' if b['feasible'] else '*'} x{b['reached']}"
                for b in s["basins"][:3])
            c = s["certificate"]
            cert = (f"{c['starts_run']} run, {c['starts_cut']} cut, {c['distinct_optima']} "
                    f"optima, best x{c['best_reached']}{' (!)' if c['best_reached_once'] else ''}")
        rel = (default - best_ref) / best_ref * 100 if best_ref < float("inf") else float("nan")
        line = (f"| {gait} | {name} | {kmh} | {default:.2f} | {local:.2f} | {many:.2f} | "
                f"{best_other:.2f} ({which}) | {rel:+.1f} % | {basins} | {cert} | "
                f"{t_search:.1f} / {t_local:.1f} |")
        print(line, flush=True)
        rows.append(dict(gait=gait, knee=name, kmh=kmh, default=default, local=local,
                         many=many, best_other=best_other, which=which, t_search=t_search,
                         t_local=t_local))
    (out / "cases.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
