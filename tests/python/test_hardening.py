"""Issue #22 (hardening) from Python: integer and float arguments at their limits, limits
that agree, output paths that are not regular files, capped reads, sweeps checked before
any work, wrong types, overflowing results and messages. Every refusal is an
`fbknee.FbkneeError` subclass naming its input, or a `TypeError` for a wrong type."""

import math
import os

import numpy as np
import pytest

import fbknee


# --- 1. integers that overflow internal arithmetic -------------------------------------------


def test_the_largest_iteration_limit_is_no_limit():
    # `4 * max_iterations + 20` wrapped: C_W 102.154 instead of 102.047.
    big = fbknee.optimize(gait=1, knee="crossed", max_iterations=2**63 - 1, search=False)
    default = fbknee.optimize(gait=1, knee="crossed", search=False)
    assert big.status == default.status != "max_iterations"
    assert big.criterion == default.criterion


@pytest.mark.parametrize("name", ["max_iterations", "starts"])
def test_integers_beyond_64_bits_raise_the_packages_error(name):
    with pytest.raises(fbknee.InvalidParameterError, match="64-bit") as e:
        fbknee.optimize(gait=1, **{name: 2**64})
    assert e.value.field == name
    with pytest.raises(fbknee.InvalidParameterError):
        fbknee.Gait(gait=2**100)
    with pytest.raises(fbknee.InvalidParameterError) as e:
        fbknee.Gait(gait=1, samples=-(2**70))
    assert e.value.field == "samples"


def test_starts_are_bounded():
    with pytest.raises(fbknee.InvalidParameterError, match="at most 1000"):
        fbknee.optimize(gait=1, starts=2**62)


# --- 2. one set of limits --------------------------------------------------------------------


@pytest.mark.parametrize(
    "path, value",
    [
        (("run", "speed_kmh"), 1e300),
        (("shin", "length"), 1e300),
        (("knee", "a"), 1e300),
        (("run", "speed_kmh"), 1e-9),
    ],
)
def test_a_model_that_validates_is_one_every_evaluation_takes(model_dict, path, value):
    model_dict[path[0]][path[1]] = value
    with pytest.raises(fbknee.FbkneeError) as e:
        fbknee.Model.from_dict(model_dict)
    assert ".".join(path) in str(e.value)


def test_samples_are_bounded_so_that_the_finer_check_grid_fits():
    with pytest.raises(fbknee.InvalidParameterError, match="1024") as e:
        fbknee.Gait(gait=1, samples=1028)
    assert e.value.field == "samples"
    g = fbknee.Gait(gait=1, samples=1024)
    assert math.isfinite(g.evaluate(g.initial_guess())["criterion"])


# --- 3. output paths -------------------------------------------------------------------------


def test_to_file_writes_through_nothing_but_regular_files(tmp_path):
    m = fbknee.Model.default()
    target = tmp_path / "target.toml"
    target.write_text("keep")
    link = tmp_path / "link.toml"
    link.symlink_to(target)
    with pytest.raises(fbknee.IoError, match="symbolic link"):
        m.to_file(link)
    assert link.is_symlink() and target.read_text() == "keep"
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    with pytest.raises(fbknee.IoError, match="FIFO"):
        m.to_file(fifo)
    with pytest.raises(fbknee.IoError, match="character device"):
        m.to_file("/dev/null")
    # a 250-byte name fits (the temporary name is cut to fit as well)
    fits = tmp_path / ("f" * 245 + ".toml")
    m.to_file(fits)
    assert fbknee.Model.from_file(fits) == m


# --- 4. capped reads -------------------------------------------------------------------------


def test_model_files_are_read_with_a_size_cap(tmp_path):
    with pytest.raises(fbknee.IoError, match="16 MiB"):
        fbknee.Model.from_file("/dev/zero")
    big = tmp_path / "big.toml"
    big.write_bytes(b" " * ((16 << 20) + 1))
    with pytest.raises(fbknee.IoError, match="16 MiB"):
        fbknee.Biped.from_file(big)


# --- 5. sweeps checked before any work -------------------------------------------------------


def test_a_sweep_with_an_impossible_speed_does_no_work():
    with pytest.raises(fbknee.InvalidParameterError) as e:
        fbknee.sweep(gaits=1, knees="crossed", speeds_kmh=(2.2, 1e300))
    assert e.value.field == "speeds_kmh[1]"
    with pytest.raises(fbknee.InvalidParameterError, match="least walking speed"):
        fbknee.sweep(gaits=1, knees="crossed", speeds_kmh=[1e-10, 2e-10])
    with pytest.raises(fbknee.InvalidParameterError) as e:
        fbknee.sweep(gaits=1, knees="crossed", speeds_kmh=[2.2, 10**400])
    assert e.value.field == "speeds_kmh[1]"


# --- 6. types --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "call",
    [
        lambda: fbknee.Gait(gait=True),
        lambda: fbknee.Gait(gait=np.bool_(True)),
        lambda: fbknee.Gait(gait=1.0),
        lambda: fbknee.Gait(gait=1, samples=True),
        lambda: fbknee.Gait(gait=1, speed_kmh="2.2"),
        lambda: fbknee.Gait(gait=1, speed_kmh=True),
        lambda: fbknee.optimize(gait=1, max_iterations=True),
        lambda: fbknee.sweep(speeds_kmh="2.2"),
        lambda: fbknee.sweep(speeds_kmh=["2.2"]),
        lambda: fbknee.sweep(speeds_kmh=[True]),
        lambda: fbknee.sweep(client="x"),
        lambda: fbknee.FourBar().pose(True),
        lambda: fbknee.FourBar().pose("0.1"),
    ],
)
def test_wrong_types_are_type_errors(call):
    with pytest.raises(TypeError):
        call()


def test_numpy_integers_and_python_ints_are_integers():
    assert fbknee.Gait(gait=np.int64(1), samples=np.int32(16)).samples == 16


def test_a_float_argument_beyond_the_float_range_is_not_finite():
    fb = fbknee.FourBar()
    for call, name in [
        (lambda: fb.pose(10**400), "theta"),
        (lambda: fb.motor_state(-(10**400)), "theta"),
        (lambda: fb.theta_from_motor(10**400), "alpha"),
        (lambda: fb.freudenstein(0.0, 10**400), "theta"),
    ]:
        with pytest.raises(fbknee.NotFiniteError) as e:
            call()
        assert e.value.what == name
    # speeds are refused as NaN always was: InvalidParameterError on speed_kmh
    with pytest.raises(fbknee.InvalidParameterError) as e:
        fbknee.Gait(gait=1, speed_kmh=10**400)
    assert e.value.field == "speed_kmh"


def _state(b):
    x, xd, _ = b.complete_single_support(np.zeros(6), np.zeros(6), np.zeros(6))
    return x, xd


def test_results_that_overflow_for_huge_finite_input_are_errors_naming_it():
    b = fbknee.Biped.default()
    x, xd = _state(b)
    huge_xd = xd.copy()
    huge_xd[3] = 1e200
    with pytest.raises(fbknee.InvalidParameterError) as e:
        b.kinetic_energy(x, huge_xd)
    assert e.value.field == "xd[3]"
    with pytest.raises(fbknee.InvalidParameterError) as e:
        b.bias_forces(x, huge_xd)
    assert e.value.field == "xd[3]"
    huge_x = x.copy()
    huge_x[-1] = 1e308
    with pytest.raises(fbknee.InvalidParameterError) as e:
        b.com(huge_x)
    assert e.value.field == f"x[{b.n - 1}]"
    # an impact is linear in the velocities: 1e200 stays finite, 1e308 overflows (the core
    # reports it as a singular KKT matrix, impact.rs: not this layer's to rename)
    assert np.all(np.isfinite(b.impact(x, huge_xd)["xd_plus"]))
    huge_xd[3] = 1e308
    with pytest.raises(fbknee.FbkneeError):
        b.impact(x, huge_xd)
    # ordinary states are untouched
    assert math.isfinite(b.kinetic_energy(x, xd))


# --- 7. messages -----------------------------------------------------------------------------


def test_json_errors_name_the_field_and_a_bom_is_read_like_toml():
    m = fbknee.Model.default()
    text = m.to_json().replace('"mass": 2.188', '"mass": "heavy"', 1)
    with pytest.raises(fbknee.ParseError, match="shin.mass"):
        fbknee.Model.from_json(text)
    assert fbknee.Model.from_json("\ufeff" + m.to_json()) == m
    assert fbknee.Model.from_toml("\ufeff" + m.to_toml()) == m


def test_huge_values_are_cut_in_messages():
    m = fbknee.Model.default()
    text = m.to_json().replace('"crossed"', '"' + "k" * 5000 + '"', 1)
    with pytest.raises(fbknee.ParseError) as e:
        fbknee.Model.from_json(text)
    assert len(str(e.value)) < 600
    with pytest.raises(fbknee.UnknownOptionError) as e:
        fbknee.Gait(gait=1, knee="q" * 5000)
    assert len(str(e.value)) < 300
