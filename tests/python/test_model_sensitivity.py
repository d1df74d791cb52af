"""`GaitNlp.model_sensitivity`: exact derivatives of C_W and the constraints with respect to
the model's parameters (the four-bar's lengths and bar masses, the segment masses) at fixed
chart values, against central differences over rebuilt models; typed refusals."""

import numpy as np
import pytest

import fbknee


def _evaluate(model, gait, x):
    """C_W and constraints at the point `x` of the NLP on `model` (the chart's scaling
    depends on the variables' kinds only, so `x` is the same chart point on every model)."""
    nlp = fbknee.GaitNlp(fbknee.Gait(gait=gait, model=model, speed_kmh=2.2))
    f, g = nlp.evaluate(x)
    return f * nlp.criterion_scale, g


def _set(d, name, value):
    section, field = name.split(".")
    d[section][field] = value


@pytest.mark.parametrize("gait,knee", [(1, "crossed"), (1, "revolute"), (2, "open")])
def test_model_derivatives_match_central_differences(gait, knee):
    model = fbknee.Model.default(knee)
    nlp = fbknee.GaitNlp(fbknee.Gait(gait=gait, model=model, speed_kmh=2.2))
    x = nlp.x0
    s = nlp.model_sensitivity(x)
    names = s["params"]
    if knee == "revolute":
        assert all(not n.startswith("knee.") for n in names)
    else:
        assert {"knee.a", "knee.b", "knee.c", "knee.d"} <= set(names)
    f0, g0 = _evaluate(model, gait, x)
    assert s["criterion"] == pytest.approx(f0, rel=1e-12)
    np.testing.assert_allclose(s["constraints"], g0, rtol=0, atol=1e-12)
    assert s["constraint_jacobian"].shape == (nlp.n_ineq, len(names))
    base = model.to_dict()
    for j, name in enumerate(names):
        section, field = name.split(".")
        v = base[section][field]
        h = 1e-4 * abs(v)
        out = []
        for sign in (1.0, -1.0):
            d = model.to_dict()
            _set(d, name, v + sign * h)
            out.append(_evaluate(fbknee.Model.from_dict(d), gait, x))
        dc = (out[0][0] - out[1][0]) / (2 * h)
        dg = (out[0][1] - out[1][1]) / (2 * h)
        # p dC/dp and p dg/dp (comparable across lengths and masses), central differences'
        # accuracy.
        assert v * s["criterion_gradient"][j] == pytest.approx(v * dc, rel=1e-5, abs=1e-6)
        err = np.abs(v * s["constraint_jacobian"][:, j] - v * dg)
        assert err.max() <= 1e-5 * max(1.0, np.abs(v * dg).max()), name


def test_model_sensitivity_refuses_unknown_and_inapplicable_parameters():
    nlp = fbknee.GaitNlp(fbknee.Gait(gait=1, knee="revolute", speed_kmh=2.2))
    with pytest.raises(fbknee.FbkneeError):
        nlp.model_sensitivity(nlp.x0, ["knee.e"])
    with pytest.raises(fbknee.FbkneeError):
        nlp.model_sensitivity(nlp.x0, ["knee.a"])
    with pytest.raises(fbknee.FbkneeError):
        nlp.model_sensitivity(nlp.x0, ["shin.mass", "shin.mass"])
    s = nlp.model_sensitivity(nlp.x0, ["thigh.mass"])
    assert s["params"] == ["thigh.mass"] and s["constraint_jacobian"].shape[1] == 1
