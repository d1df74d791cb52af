"""The two front ends over the one core: the `fbknee` binary and the Python package give
bit-identical numbers for identical inputs (issue "One numeric kernel", "one home per
rule").

- evaluation at the built-in start, both gaits, ``--samples`` 12, 32 and 44 (double
  support gets a quarter rounded up to even in both), compared record for record;
- the paper's vectors (``--paper`` and ``Gait.paper_params``), both gaits;
- a short optimisation (gait 1, a few SQP iterations, ``--local`` / ``search=False``);
- the default search, cut short (gait 1, ``--samples 12``, 20 SQP iterations a start): the
  same best point, certificate, basins and starts;
- the four-bar knee's analysis tables (``fbknee fourbar --format json`` and
  ``fbknee.fourbar_report``), both four-bar knees;
- a sweep started by the CLI and resumed from Python, and one started from Python and
  resumed by the CLI: the same journal format, the same rows.

The binary is ``$FBKNEE_BIN``, else the newest of ``target/{debug,release}/fbknee``
(``$CARGO_TARGET_DIR`` or the repository's ``target``; scripts/test builds it with
``cargo test --workspace`` before the wheel), else it is built with ``cargo build``.
"""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import fbknee

ROOT = Path(__file__).resolve().parents[2]

#: Keys whose values are wall times: the only numbers that differ between identical runs.
TIMES = {"elapsed_s", "time_split", "fbknee_version"}


def _binary():
    given = os.environ.get("FBKNEE_BIN")
    if given:
        return Path(given)
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    found = [target / p / "fbknee" for p in ("debug", "release")]
    found = [p for p in found if p.is_file()]
    if not found:
        subprocess.run(
            ["cargo", "build", "-q", "-p", "fbknee-cli"], cwd=ROOT, check=True
        )
        found = [target / "debug" / "fbknee"]
    return max(found, key=lambda p: p.stat().st_mtime)


@pytest.fixture(scope="module")
def cli():
    exe = _binary()

    def run(*args, ok=(0,)):
        p = subprocess.run(
            [str(exe), *map(str, args)], capture_output=True, text=True, timeout=300
        )
        assert p.returncode in ok, f"fbknee {' '.join(map(str, args))}:\n{p.stderr}"
        return p

    return run


def _without_times(v):
    """`v` (parsed JSON) without the wall-time fields."""
    if isinstance(v, dict):
        return {k: _without_times(x) for k, x in v.items() if k not in TIMES}
    if isinstance(v, list):
        return [_without_times(x) for x in v]
    return v


def _same(a, b, where="."):
    """Exact equality of parsed JSON (floats compared bit for bit), naming the first
    difference."""
    assert type(a) is type(b), f"{where}: {type(a).__name__} vs {type(b).__name__}"
    if isinstance(a, dict):
        assert a.keys() == b.keys(), f"{where}: keys {sorted(a.keys() ^ b.keys())}"
        for k in a:
            _same(a[k], b[k], f"{where}/{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), f"{where}: length {len(a)} vs {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, float):
        assert np.float64(a).tobytes() == np.float64(b).tobytes(), f"{where}: {a!r} vs {b!r}"
    else:
        assert a == b, f"{where}: {a!r} vs {b!r}"


@pytest.mark.parametrize("gait", [1, 2])
@pytest.mark.parametrize("samples", [12, 32, 44])
def test_evaluation_at_the_built_in_start_is_the_same(cli, tmp_path, gait, samples):
    out = tmp_path / "e.json"
    cli("evaluate", "--gait", gait, "--samples", samples, "--speed", "2.2km/h", "--out", out)
    from_cli = json.loads(out.read_text())
    g = fbknee.Gait(gait, samples=samples, speed_kmh=fbknee.parse_speed("2.2km/h"))
    assert (g.samples, g.samples_ds) == (samples, -(-samples // 4) + (-(-samples // 4)) % 2)
    params = g.initial_guess()
    from_py = json.loads(g.record_json(params))
    _same(from_cli["record"], from_py)
    _same(from_cli["params"], params.tolist())
    assert from_cli["record"]["samples"][-1]["t"] == from_py["samples"][-1]["t"]


@pytest.mark.parametrize("gait", [1, 2])
def test_the_paper_vectors_are_read_the_same(cli, tmp_path, gait):
    out = tmp_path / "p.json"
    cli("evaluate", "--gait", gait, "--paper", "--speed", "2.2km/h", "--out", out)
    from_cli = json.loads(out.read_text())
    g = fbknee.Gait(gait, speed_kmh=2.2)
    params = g.paper_params()
    _same(from_cli["params"], params.tolist())
    _same(from_cli["record"], json.loads(g.record_json(params)))


def test_a_short_optimisation_ends_at_the_same_point(cli, tmp_path):
    out = tmp_path / "o.json"
    cli("optimize", "--gait", "1", "--local", "--max-iterations", "4", "--out", out, ok=(0, 1))
    from_cli = json.loads(out.read_text())
    r = fbknee.optimize(gait=1, max_iterations=4, search=False)
    from_py = json.loads(r.to_json())
    for key in ("status", "criterion", "params", "chart", "iterations", "record"):
        _same(_without_times(from_cli["result"][key]), _without_times(from_py[key]), key)


def test_the_default_search_ends_at_the_same_point(cli, tmp_path):
    # both defaults (the search), cut short to stay cheap: 20 iterations a start (the
    # probe is 15, so starts are probed, cut or continued) on 12 samples
    out = tmp_path / "s.json"
    cli("optimize", "--gait", "1", "--samples", "12", "--max-iterations", "20", "--out", out,
        ok=(0, 1))
    from_cli = json.loads(out.read_text())
    r = fbknee.optimize(gait=1, samples=12, max_iterations=20)
    from_py = json.loads(r.to_json())
    for key in ("status", "criterion", "params", "chart", "iterations", "record"):
        _same(_without_times(from_cli["result"][key]), _without_times(from_py[key]), key)
    search = from_cli["search"]
    c = r.certificate
    for key, value in search["certificate"].items():
        _same(value, c[key], f"certificate/{key}")
    for key in ("best_start", "theta_star", "flexion_names", "evaluations", "interrupted"):
        _same(search[key], c[key], key)
    assert len(search["basins"]) == len(r.basins)
    for i, (a, b) in enumerate(zip(search["basins"], r.basins)):
        b = {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in b.items()}
        _same(a, b, f"basins[{i}]")
    assert len(search["starts"]) == len(r.search_starts)
    for a, b in zip(search["starts"], r.search_starts):
        assert a["origin_text"] == b["origin"] and a["outcome"] == b["outcome"]
        for key in ("criterion", "max_violation", "feasible", "iterations", "basin", "error"):
            _same(a[key], b[key], f"starts[{a['index']}]/{key}")


@pytest.mark.parametrize("knee", ["crossed", "open"])
def test_the_four_bar_tables_are_the_same(cli, knee):
    p = cli("fourbar", "--knee", knee, "--format", "json", "--range", "full",
            "--step-deg", "7.5")
    _same(json.loads(p.stdout), fbknee.fourbar_report(knee=knee, range="full", step_deg=7.5))


SWEEP = dict(gaits=[1], knees=["crossed"], speeds_kmh="2.0,2.2km/h", starts=1,
             max_iterations=3)


def _cli_sweep(cli, out, *extra):
    return cli("sweep", "--gait", "1", "--knee", "crossed", "--speeds", SWEEP["speeds_kmh"],
               "--starts", "1", "--max-iterations", "3", "--jobs", "1", "--quiet",
               "--out", out, *extra, ok=(0, 1))


def _py_sweep(out, resume=False):
    return fbknee.sweep(
        gaits=SWEEP["gaits"], knees=SWEEP["knees"],
        speeds_kmh=fbknee.parse_speeds(SWEEP["speeds_kmh"]), starts=1, jobs=1,
        max_iterations=SWEEP["max_iterations"], journal=out, resume=resume,
    )


def _journal(folder):
    lines = (folder / "results.jsonl").read_text().splitlines()
    rows = [_without_times(json.loads(line)) for line in lines if line.strip()]
    # each case's own run, then the sharing pass's improvements of it
    return sorted(rows, key=lambda r: (r["speed_kmh"], r.get("round", 0)))


def _keep_first_row(folder):
    path = folder / "results.jsonl"
    first = path.read_text().splitlines(keepends=True)[0]
    path.write_text(first)


def test_a_sweep_resumes_across_the_front_ends(cli, tmp_path):
    # The reference: one uninterrupted sweep by the CLI.
    full = tmp_path / "full"
    _cli_sweep(cli, full)
    reference = _journal(full)
    assert [r["speed_kmh"] for r in reference if r["round"] == 0] == [2.0, 2.2]

    # Started by the CLI, cut to its first row, resumed from Python.
    a = tmp_path / "cli-then-py"
    _cli_sweep(cli, a)
    _keep_first_row(a)
    rows = _py_sweep(a, resume=True)
    assert [r["speed_kmh"] for r in rows] == [2.0, 2.2]
    _same(_journal(a), reference)
    assert (a / "summary.csv").read_text().count("\n") == 3

    # Started from Python, cut to its first row, resumed by the CLI.
    b = tmp_path / "py-then-cli"
    _py_sweep(b)
    _same(_journal(b), reference)
    _keep_first_row(b)
    p = _cli_sweep(cli, b, "--resume")
    assert "1 already done, 1 run now" in p.stdout
    _same(_journal(b), reference)

    # Python refuses to overwrite a journal, as the CLI does.
    with pytest.raises(fbknee.BadFileError, match="resume"):
        _py_sweep(b)


def test_default_starts_are_one_rule(cli, tmp_path):
    # Neither front end given starts: gait 2 runs the core's DEFAULT_STARTS_GAIT2 (4) in
    # both, so a folder the CLI started with its defaults resumes from Python's defaults.
    a, b = tmp_path / "cli", tmp_path / "py"
    cli("sweep", "--gait", "2", "--knee", "crossed", "--speeds", "2.2km/h", "--max-iterations",
        "3", "--jobs", "1", "--quiet", "--out", a, ok=(0, 1))
    rows = fbknee.sweep(gaits=[2], knees=["crossed"], speeds_kmh=[2.2], max_iterations=3,
                        jobs=1, journal=b)
    assert len(rows) == 1
    _same(_journal(a), _journal(b))
    again = fbknee.sweep(gaits=[2], knees=["crossed"], speeds_kmh=[2.2], max_iterations=3,
                         jobs=1, journal=a, resume=True)
    assert len(again) == 1
