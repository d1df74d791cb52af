"""`fbknee.simulate` against `fbknee simulate`: the same result file (the gait-1 crossed-knee
optimum of the suite's fixture, written by `fbknee evaluate --out`), one step with the exact
feed-forward and zero gains, gives the same numbers in both front ends (one core), and bad
input raises the core's typed errors."""

import json
from pathlib import Path

import numpy as np
import pytest

import fbknee
from test_parity import _binary

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def result_file(tmp_path_factory):
    rows = json.loads((ROOT / "tests/data/optima_fc96b3f.json").read_text())
    row = next(r for r in rows if r["gait"] == 1 and r["knee"] == "crossed")
    d = tmp_path_factory.mktemp("simulate")
    params = d / "params.json"
    params.write_text(json.dumps(row["params"]))
    out = d / "g1.json"
    import subprocess

    subprocess.run(
        [str(_binary()), "evaluate", "--gait", "1", "--knee", "crossed", "--speed",
         "2.2km/h", "--params", str(params), "--out", str(out)],
        check=True, capture_output=True, timeout=300,
    )
    return out


def test_simulate_matches_the_cli(result_file, tmp_path):
    import subprocess

    out = tmp_path / "sim.json"
    subprocess.run(
        [str(_binary()), "simulate", "--result", str(result_file), "--steps", "1",
         "--kp", "0", "--kd", "0", "--no-motor-limits", "--out", str(out)],
        check=True, capture_output=True, timeout=300,
    )
    cli = json.loads(out.read_text())
    py = fbknee.simulate(result_file, steps=1, kp=0.0, kd=0.0, motor_limits=False)
    assert py["steps_walked"] == cli["steps_walked"] == 1
    assert py["fall"] is None and cli["fall"] is None
    for key in ("tracking_rms", "tracking_max", "criterion_measured", "max_drift"):
        assert py[key] == cli[key], key
    assert py["steps"] == cli["steps"]
    t = py["trajectory"]
    assert isinstance(t["x"], np.ndarray) and t["x"].ndim == 2
    np.testing.assert_array_equal(t["t"], np.asarray(cli["trajectory"]["t"]))
    np.testing.assert_array_equal(t["x"], np.asarray(cli["trajectory"]["x"]))
    assert py["tracking_max"] < 3e-6


def test_bad_input_raises_typed_errors(result_file):
    with pytest.raises(fbknee.InvalidParameterError):
        fbknee.simulate(result_file, steps=1, kp=float("nan"))
    with pytest.raises(fbknee.InvalidParameterError, match="steps.*-3"):
        fbknee.simulate(result_file, steps=-3)
    # a step that would never end a simulated second (t + dt == t), issue 28
    with pytest.raises(fbknee.InvalidParameterError, match="dt"):
        fbknee.simulate(result_file, steps=1, dt=1e-300)
    with pytest.raises(fbknee.UnknownOptionError):
        fbknee.simulate(result_file, steps=1, integrator="euler")
    with pytest.raises(fbknee.FbkneeError):
        fbknee.simulate(result_file.parent / "params.json", steps=1)
