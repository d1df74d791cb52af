"""The paper's claims have one home, the core's ``report::claims``: ``fbknee reproduce``
prints and writes them, ``fbknee.paper_claims`` reads its ``results.json`` back and
judges it with the same rules, so both give the same verdicts and numbers.
"""

import json
import re
import subprocess

import pytest

import fbknee
from test_parity import _binary


@pytest.fixture(scope="module")
def reproduction(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    p = subprocess.run(
        [str(_binary()), "reproduce", "--quick", "--speeds", "2.2km/h", "--jobs", "2",
         "--out", str(out)],
        capture_output=True, text=True, timeout=600,
    )
    assert p.returncode in (0, 1), p.stderr
    return out, p.stdout


def test_python_gives_the_verdicts_the_cli_printed(reproduction):
    out, stdout = reproduction
    claims = fbknee.paper_claims(out / "results.json")
    printed = [line.strip() for line in stdout.splitlines() if re.match(r"\s+\([a-f]\) ", line)]
    assert [c["line"] for c in claims["claims"]] == printed
    assert [c["id"] for c in claims["claims"]] == list("abcdef")
    for c in claims["claims"]:
        assert c["holds"] in (True, False, None)
        assert c["verdict"] in ("HOLDS", "DOES NOT HOLD", "CANNOT BE CHECKED (no converged pair)")
    # Each claim names the optima that decide it and where each came from.
    report = (out / "REPORT.md").read_text()
    for c in claims["claims"]:
        assert c["basins"], c
        assert all(re.search(r"\((own|from .+|own, search: .+)\)$", b) for b in c["basins"]), c
        assert "Decided by: " + "; ".join(c["basins"]) + "." in report
    # The folder is accepted for its results.json.
    assert fbknee.paper_claims(out) == claims


def test_the_knee_verdicts_are_the_report_rows(reproduction):
    out, _ = reproduction
    claims = fbknee.paper_claims(out / "results.json")
    report = (out / "REPORT.md").read_text()
    verdicts = claims["knee_verdicts"]
    # Gait 1 at 2.2 km/h: the four four-bar variants against both revolute knees.
    g1 = [v for v in verdicts if v["gait"] == 1]
    assert {v["variant"] for v in g1} == {
        "crossed / shin_b", "crossed / flexion", "open / shin_b", "open / flexion",
    }
    rows = json.loads((out / "results.json").read_text())["runs"]
    for v in verdicts:
        assert f"| {v['gait']} | {v['speed_kmh']} | {v['variant']} | {v['criterion']:.2f} |" in report
        # The best optimum of the case among every row that ran it.
        same = [
            r["row"]["criterion"] for r in rows
            if r["row"]["gait"] == v["gait"] and r["row"]["success"]
            and r["row"]["speed_kmh"] == v["speed_kmh"]
            and (r["run"] == v["variant"] or (r["run"] == "main sweep" and v["variant"] == f"{r['row']['knee']} / shin_b"))
        ]
        assert v["criterion"] == min(same)
        if v["plain"] is not None:
            assert v["cheaper_than_plain"] == (v["criterion"] < v["plain"])


def test_a_file_that_is_not_a_reproduction_is_refused(tmp_path):
    bad = tmp_path / "results.json"
    bad.write_text("[1, 2, 3]")
    with pytest.raises(fbknee.BadFileError):
        fbknee.paper_claims(bad)
    with pytest.raises(fbknee.IoError):
        fbknee.paper_claims(tmp_path / "missing.json")
