"""Property tests (hypothesis) over the public API's argument space (issue #22, item 9):
whatever the arguments, a call returns finite numbers or refuses with a
`fbknee.FbkneeError` subclass naming the argument (or a `TypeError` for a wrong type);
nothing else escapes (no OverflowError, AttributeError, panic). `scripts/fuzz` runs many
more examples (FBKNEE_HYPOTHESIS_EXAMPLES)."""

import math
import os

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import fbknee  # noqa: E402

EXAMPLES = int(os.environ.get("FBKNEE_HYPOTHESIS_EXAMPLES", "60"))
SETTINGS = settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    database=None,
)

# Anything a caller might pass: numbers at every scale, booleans, strings, None, containers.
ANYTHING = st.one_of(
    st.integers(min_value=-(2**80), max_value=2**80),
    st.sampled_from([0, 1, 2, 3, -1, 4, 16, 1024, 1028, 2**63 - 1, 2**64, 10**400]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e300, -1e300, 1e-300, 2.2, 0.5]),
    st.booleans(),
    st.text(max_size=8),
    st.none(),
    st.lists(st.integers(), max_size=2),
)


def _finite(value):
    """Every number in a result (dicts, tuples, arrays) is finite; None is allowed."""
    if value is None or isinstance(value, (str, bool)):
        return True
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return all(_finite(v) for v in value)
    if isinstance(value, np.ndarray):
        return bool(np.all(np.isfinite(value)))
    if isinstance(value, (int, float, np.floating, np.integer)):
        return math.isfinite(float(value))
    return True


def _refusal_names(e, names):
    """A refusal names one of `names` (its message or its `field`/`what` attribute)."""
    text = " ".join(
        str(x) for x in (e, getattr(e, "field", ""), getattr(e, "what", "")) if x is not None
    )
    return any(n in text for n in names)


def _call(f, names):
    """Runs f(): a finite result, or a typed refusal naming one of `names`."""
    try:
        result = f()
    except TypeError:
        return None
    except fbknee.FbkneeError as e:
        assert _refusal_names(e, names), f"{type(e).__name__} does not name {names}: {e}"
        return None
    assert _finite(result), f"non-finite result {result!r}"
    return result


@SETTINGS
@given(gait=ANYTHING, speed_kmh=ANYTHING, samples=ANYTHING)
def test_gait_arguments(gait, speed_kmh, samples):
    g = _call(
        lambda: fbknee.Gait(gait=gait, speed_kmh=speed_kmh, samples=samples),
        ["gait", "speed", "samples"],
    )
    if g is not None:
        assert g.gait in (1, 2) and math.isfinite(g.speed_kmh)


@SETTINGS
@given(theta=ANYTHING, other=ANYTHING)
def test_four_bar_arguments(theta, other):
    fb = fbknee.FourBar()
    _call(lambda: fb.pose(theta), ["theta", "flexion", "four-bar"])
    _call(lambda: fb.motor_state(theta), ["theta", "flexion", "four-bar"])
    _call(lambda: fb.theta_from_motor(theta), ["alpha", "motor"])
    _call(lambda: fb.freudenstein(theta, other), ["phi_b", "theta"])
    _call(lambda: fb.bar_angles(theta, other), ["q_shin", "q_thigh", "four-bar", "flexion"])


STATE_ENTRY = st.one_of(
    st.floats(min_value=-1e308, max_value=1e308),
    st.sampled_from([0.0, 1e200, -1e200, 1e154, 1e-300]),
)


@SETTINGS
@given(
    x=st.lists(STATE_ENTRY, min_size=13, max_size=13),
    xd=st.lists(STATE_ENTRY, min_size=13, max_size=13),
)
def test_biped_state_functions(x, xd):
    b = fbknee.Biped.default()
    x, xd = np.array(x), np.array(xd)
    names = ["x", "xd", "singular", "point"]
    for f in (
        lambda: b.kinetic_energy(x, xd),
        lambda: b.potential_energy(x),
        lambda: b.bias_forces(x, xd),
        lambda: b.com(x),
        lambda: b.com_velocity(x, xd),
        lambda: b.linear_momentum(x, xd),
        lambda: b.mass_matrix(x),
    ):
        _call(f, names)


MODEL_FIELDS = [
    ("gravity",),
    ("shin", "length"),
    ("shin", "mass"),
    ("thigh", "inertia"),
    ("foot", "length"),
    ("knee", "a"),
    ("knee", "d"),
    ("run", "speed_kmh"),
    ("run", "friction"),
    ("run", "samples_single_support"),
    ("run", "samples_double_support"),
    ("run", "limits", "knee_max_deg"),
    ("run", "torque", "gamma_max"),
]


@SETTINGS
@given(field=st.sampled_from(MODEL_FIELDS), value=ANYTHING)
def test_a_model_that_loads_is_one_every_gait_takes(field, value):
    d = fbknee.Model.default().to_dict()
    node = d
    for k in field[:-1]:
        node = node[k]
    node[field[-1]] = value
    name = ".".join(field)
    m = _call(lambda: fbknee.Model.from_dict(d), [name, field[-1], "(the dict)", "model"])
    if m is not None:
        for gait in (1, 2):
            g = fbknee.Gait(gait=gait, model=m)
            assert math.isfinite(g.speed_kmh)
