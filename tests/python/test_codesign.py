"""The co-design has one home, the core's ``codesign`` module: ``fbknee codesign`` and
``fbknee.codesign`` run it on the same request and give the same numbers; bad requests
are typed errors; the report reads back."""

import json
import subprocess

import pytest

import fbknee
from test_parity import _binary

QUICK = dict(gait=1, speeds="2.2km/h", samples=12, quick=True, references=False, jobs=2)


@pytest.fixture(scope="module")
def cli_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("codesign")
    p = subprocess.run(
        [str(_binary()), "codesign", "--gait", "1", "--speeds", "2.2km/h", "--samples", "12",
         "--quick", "--no-references", "--no-figures", "--jobs", "2", "--out", str(out)],
        capture_output=True, text=True, timeout=600,
    )
    assert p.returncode == 0, p.stderr
    return out, json.loads((out / "codesign.json").read_text())


def test_python_gives_the_cli_numbers(cli_report, tmp_path):
    out, cli = cli_report
    py = fbknee.codesign(out=tmp_path, **QUICK)
    assert sorted(py["written"]) == sorted(
        str(tmp_path / f) for f in ("winner.toml", "codesign.json"))
    a, b = cli["motors"][cli["best"]], py["motors"][py["best"]]
    assert a["lengths"] == b["lengths"]
    assert a["criterion"] == b["criterion"]
    assert [s["criterion"] for s in a["speeds"]] == [s["criterion"] for s in b["speeds"]]
    assert cli["verdict"] == py["verdict"]
    # The winner is a model like any other.
    w = fbknee.Model.from_file(str(out / "winner.toml"))
    assert w.to_dict()["knee"]["a"] == a["lengths"][0]


def test_the_winner_improves_on_table_1_and_satisfies_its_constraints(cli_report):
    _, r = cli_report
    w = r["motors"][r["best"]]
    s = w["speeds"][0]
    assert w["feasible"]
    assert s["criterion"] <= s["start_criterion"] * (1 + 1e-9)
    assert s["max_violation"] <= 1e-6
    assert s["min_mu"] >= 0.3 - 1e-6
    assert w["linkage"]["singularities_in_range"] == []
    for (lo, hi), x in zip(r["bounds"], w["lengths"]):
        assert lo - 1e-12 <= x <= hi + 1e-12
    # Bar masses follow the lengths by the mass-per-metre rule.
    rho_b, rho_d = r["mass_per_metre"]
    assert w["masses"][0] == pytest.approx(rho_b * w["lengths"][1], rel=1e-14)
    assert w["masses"][1] == pytest.approx(rho_d * w["lengths"][3], rel=1e-14)


def test_the_report_reads_back(cli_report):
    out, cli = cli_report
    back = fbknee.read_codesign(out)
    assert back["motors"][0]["lengths"] == cli["motors"][0]["lengths"]
    with pytest.raises(fbknee.BadFileError):
        fbknee.read_codesign(out / "winner.toml")


def test_bad_requests_are_typed_errors():
    with pytest.raises(fbknee.InvalidParameterError):
        fbknee.codesign(knee="revolute", **{k: v for k, v in QUICK.items()})
    with pytest.raises(fbknee.UnknownOptionError):
        fbknee.codesign(motor="elbow", **QUICK)
    with pytest.raises(fbknee.UnknownOptionError):
        fbknee.codesign(**{**QUICK, "gait": 3})
    with pytest.raises(fbknee.InvalidParameterError):
        fbknee.codesign(**{**QUICK, "speeds": [1.5, 2.2], "weights": [1.0]})
    with pytest.raises(fbknee.InvalidParameterError):
        fbknee.codesign(**{**QUICK, "speeds": "-1km/h"})
    # Bounds admitting no linkage: refused before any optimisation.
    d = fbknee.Model.default().to_dict()
    d["codesign"] = {"a": [0.010, 0.011], "b": [0.050, 0.060], "c": [0.010, 0.011],
                     "d": [0.010, 0.011]}
    with pytest.raises(fbknee.InvalidParameterError, match="codesign bounds"):
        fbknee.codesign(model=fbknee.Model.from_dict(d), **QUICK)
