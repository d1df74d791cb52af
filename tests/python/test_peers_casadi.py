"""The CasADi peer (benches/peers/casadi_gait1.py) against fbknee's gait-1 NLP: the same
C_W and constraint vector, row for row, to 1e-9 relative at the built-in start, at our
optimum and at a perturbed point, for the crossed, revolute and open knees; its exact
derivatives (CasADi's) against fbknee's (forward-mode AD). CI installs CasADi
(crates/fbknee-py/requirements-test.txt); skipped where it is not installed."""

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("casadi")

import fbknee  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benches" / "peers"))
import casadi_gait1  # noqa: E402
import solvers  # noqa: E402

KNEES = ["crossed", "revolute", "open"]
TOL = 1e-9


@pytest.fixture(scope="module", params=KNEES)
def peer(request):
    return casadi_gait1.Gait1Casadi(request.param)


@pytest.fixture(scope="module")
def points(peer):
    """The built-in start, our optimum, and a deterministic perturbation of the start."""
    nlp = peer.nlp
    r = fbknee.optimize(gait=1, model=peer.model, speed_kmh=2.2, starts=1, search=False)
    rng = np.random.default_rng(7)
    return {"start": nlp.x0, "optimum": solvers.ours_point(nlp, r),
            "perturbed": nlp.x0 + 0.05 * rng.standard_normal(nlp.n)}


def test_values_agree(peer, points):
    for name, y in points.items():
        c = peer.check(y)
        assert c["cw_rel"] <= TOL, (name, c)
        assert c["g_rel"] <= TOL, (name, c)


def test_derivatives_agree(peer, points):
    # The MX graph of the same SX functions: its derivative functions build in a third of
    # the time (test_variants_agree: its values are the SX graph's).
    jac = casadi_gait1.Gait1Casadi(peer.knee, mode="mx").derivatives()
    for name, y in points.items():
        grad, jg = (np.asarray(v) for v in jac(y))
        grad0, jg0 = peer.nlp.derivatives(np.ascontiguousarray(y))
        assert np.abs(grad.ravel() - grad0).max() <= 1e-7 * np.abs(grad0).max(), name
        assert np.abs(jg - jg0).max() <= 1e-7 * np.abs(jg0).max(), name


def test_variants_agree():
    """The reduced model (paper Eq. (22)) and the MX graph give the same numbers."""
    for kw in ({"dynamics": "reduced"}, {"mode": "mx"}):
        p = casadi_gait1.Gait1Casadi("crossed", **kw)
        c = p.check(p.nlp.x0)
        assert c["cw_rel"] <= TOL and c["g_rel"] <= TOL, (kw, c)


def test_bad_options():
    with pytest.raises(ValueError):
        casadi_gait1.Gait1Casadi("crossed", mode="jit")
    with pytest.raises(ValueError):
        casadi_gait1.Gait1Casadi("crossed", dynamics="approximate")
