"""scripts/mujoco_replay.py on gait-1 optima made by the CLI here (skipped where `mujoco` does
not import): the replay in MuJoCo under feed-forward + joint PD (Kp = 200, Kd = 20, SPEC
§10's clamp) against our rigid model. docs/EXPORT.md, "Replay", has the numbers and the
reasons for the gaps; these tests hold the facts it states:

- an optimum with 2 mm of swing clearance (the crossed knee, 2.2 km/h): its first step, which
  starts exactly on the reference, is replayed faithfully: no fall, the step's length and
  C_W within 3 % of ours, every joint variable within 0.01 rad of the reference, the loops
  closed to 0.1 mm;
- the same optimum over three steps: the second step is walked but costs clearly more than
  the first (MuJoCo's soft flat-foot impact leaves the next step off its reference, and
  the PD, weaker than gravity's toppling stiffness at the stance ankle, pays to recover);
- the default optimum (clearance 0, active): its swing toe reaches the floor before the
  landing and catches on it, so MuJoCo's first step costs more than twice our C_W;
- and, without MuJoCo, the script's reference: exact on a cubic, one-sided at impacts.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from test_mujoco import mujoco  # noqa: F401 (the fixture: skips where mujoco does not import)
from test_parity import _binary

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "mujoco_replay.py"


@pytest.fixture(scope="module")
def optima(mujoco, tmp_path_factory):  # noqa: F811
    """Gait-1 optima of the crossed knee at 2.2 km/h: the default model's and one with a
    2 mm swing clearance (`run.clearance`), each `fbknee optimize --local`."""
    exe = _binary()
    d = tmp_path_factory.mktemp("replay")
    text = subprocess.run(
        [str(exe), "model", "--print"], capture_output=True, text=True, check=True
    ).stdout
    assert "\nclearance = 0.0\n" in text
    model = d / "clearance.toml"
    model.write_text(text.replace("\nclearance = 0.0\n", "\nclearance = 0.002\n"))
    out = {}
    for name, extra in [("default", []), ("clearance", ["--model", str(model)])]:
        path = d / f"g1_{name}.json"
        p = subprocess.run(
            [str(exe), "optimize", "--gait", "1", "--knee", "crossed", "--speed", "2.2km/h",
             "--local", "--out", str(path), *extra],
            capture_output=True, text=True, timeout=900,
        )
        assert p.returncode == 0, p.stderr
        out[name] = path
    return exe, d, out


def replay(optima, name, steps):
    exe, d, paths = optima
    report = d / f"{name}_{steps}.replay.json"
    p = subprocess.run(
        [sys.executable, str(SCRIPT), str(paths[name]), "--bin", str(exe), "--steps", str(steps),
         "--json", str(report), "--workdir", str(d / f"{name}_{steps}")],
        capture_output=True, text=True, timeout=900,
    )
    assert p.returncode == 0, p.stderr
    s = json.loads(report.read_text())
    assert s["gait"] == 1 and s["knee"] == "crossed"
    assert s["settings"]["kp"] == 200 and s["settings"]["kd"] == 20
    return s


def test_first_step_follows_the_rigid_model(optima):
    s = replay(optima, "clearance", 1)
    assert not s["fell"], s["fall_reason"]
    assert s["steps_walked"] == 1
    step = s["steps"][0]
    assert abs(step["length"] / s["step_length_ours"] - 1) < 0.03, step
    assert abs(step["duration"] / s["duration_ours"] - 1) < 0.03, step
    assert abs(s["criterion_mujoco_first_step"] / s["criterion_ours"] - 1) < 0.03, s
    assert max(s["tracking_max_rad"].values()) < 0.01, s["tracking_max_rad"]
    assert s["loop_residual_max_m"] < 1e-4
    assert s["penetration_max_m"] < 3e-3


def test_the_impact_costs_the_next_step(optima):
    s = replay(optima, "clearance", 3)
    assert s["steps_walked"] >= 2, s["fall_reason"]
    first, second = s["criterion_mujoco_per_step"][:2]
    assert abs(first / s["criterion_ours"] - 1) < 0.03
    assert second > 1.3 * first, (first, second)
    if s["fell"]:
        assert s["fall_time_s"] > s["steps"][1]["t_touchdown"] and s["fall_reason"]


def test_zero_clearance_optimum_scuffs(optima):
    s = replay(optima, "default", 1)
    assert s["swing_grazes"] >= 1
    cw = s["criterion_mujoco_first_step"]
    assert cw is not None and cw > 2 * s["criterion_ours"], s


def load_script():
    """scripts/mujoco_replay.py as a module (it imports mujoco only when run)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("mujoco_replay", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_reference_interpolates_one_sided_at_impacts(tmp_path):
    """The reference: cubic Hermite on (qpos, qvel) is exact for a cubic, torques linear,
    the later of two rows at an impact's time from that time on, the last row held past the
    end; legs mirror by name."""
    R = load_script()
    p = lambda t: 2 * t**3 - t**2 + 0.5 * t + 0.1  # noqa: E731
    v = lambda t: 6 * t**2 - 2 * t + 0.5  # noqa: E731
    rows = ["t,phase,qpos:hip1,qvel:hip1,ctrl:hip1"]
    times = [0.0, 0.1, 0.2, 0.2, 0.3]
    for k, t in enumerate(times):
        jump = 1.0 if k >= 3 else 0.0  # a velocity jump at t = 0.2 (rows 2 and 3)
        phase = "ds" if k < 3 else "ss"
        rows.append(f"{t},{phase},{p(t)},{v(t) + jump},{10 * t + jump}")
    path = tmp_path / "x.trajectory.csv"
    path.write_text("\n".join(rows) + "\n")
    ref = R.Reference(path)
    assert ref.joints == ["hip1"] and ref.actuators == ["hip1"]
    assert ref.duration == 0.3 and ref.duration_ds == 0.2
    for t in [0.0, 0.03, 0.1, 0.17, 0.1999]:
        q, qd, c = ref.at(t)
        assert abs(q[0] - p(t)) < 1e-12 and abs(qd[0] - v(t)) < 1e-12, t
        assert abs(c[0] - 10 * t) < 1e-12
    q, qd, c = ref.at(0.2)
    assert abs(q[0] - p(0.2)) < 1e-12 and abs(qd[0] - (v(0.2) + 1)) < 1e-12 and c[0] == 3.0
    q, qd, c = ref.at(0.35)
    assert q[0] == p(0.3) and qd[0] == v(0.3) + 1 and c[0] == 10 * 0.3 + 1
    assert [R.swap_leg(n) for n in ["hip1", "thigh_bar_b2", "root_x"]] == ["hip2", "thigh_bar_b1", "root_x"]
