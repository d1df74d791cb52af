"""fbknee.Model (crates/fbknee-py/src/model.rs): built-ins, round trips through TOML, JSON,
dicts and files, and every kind of bad input raising its own ValueError subclass."""

import math
import os
import pathlib

import pytest

import fbknee
from conftest import with_knee

KINDS = ["crossed", "open", "revolute"]


@pytest.mark.parametrize("kind", KINDS)
def test_default_matches_reference_masses(kind, reference):
    m = fbknee.Model.default(kind)
    assert m.knee_kind == kind
    assert m.motor == "shin_b"
    assert math.isclose(
        m.total_mass, reference["standing"][kind]["total_mass"], abs_tol=1e-12
    )


def test_default_is_crossed_and_repr_names_it():
    m = fbknee.Model.default()
    assert m.knee_kind == "crossed"
    assert repr(m) == "Model(knee_kind='crossed', motor='shin_b', total_mass=41.952)"


def test_equality_and_hash():
    assert fbknee.Model.default() == fbknee.Model.default("crossed")
    assert fbknee.Model.default() != fbknee.Model.default("open")
    assert fbknee.Model.default() != "crossed"
    with pytest.raises(TypeError):
        hash(fbknee.Model.default())


@pytest.mark.parametrize("kind", KINDS)
def test_toml_round_trip(kind):
    m = fbknee.Model.default(kind)
    text = m.to_toml()
    assert "[knee]" in text
    assert fbknee.Model.from_toml(text) == m


@pytest.mark.parametrize("kind", KINDS)
def test_json_round_trip(kind):
    m = fbknee.Model.default(kind)
    text = m.to_json()
    assert text.lstrip().startswith("{")
    assert fbknee.Model.from_json(text) == m


@pytest.mark.parametrize("kind", KINDS)
def test_dict_round_trip(kind):
    m = fbknee.Model.default(kind)
    d = m.to_dict()
    assert d["knee"]["kind"] == kind
    assert d["shin"]["mass"] == 2.188
    assert fbknee.Model.from_dict(d) == m


def test_to_dict_is_a_fresh_copy_and_edits_go_through_from_dict(model_dict):
    m = fbknee.Model.default()
    d = m.to_dict()
    d["shin"]["mass"] = 3.188
    assert m.to_dict()["shin"]["mass"] == 2.188
    edited = fbknee.Model.from_dict(d)
    assert math.isclose(edited.total_mass, m.total_mass + 2.0, abs_tol=1e-12)
    assert edited != m


@pytest.mark.parametrize("name", ["model.toml", "model.json", "model"])
@pytest.mark.parametrize("as_path", [True, False])
def test_file_round_trip(tmp_path, name, as_path):
    m = fbknee.Model.default("open")
    path = tmp_path / name
    m.to_file(path if as_path else str(path))
    text = path.read_text()
    assert text.lstrip().startswith("{") == name.endswith(".json")
    assert fbknee.Model.from_file(path if as_path else str(path)) == m
    # Written atomically: only the target is left behind, no temporary file.
    assert sorted(os.listdir(tmp_path)) == [name]


def test_to_file_replaces_an_existing_file(tmp_path):
    path = tmp_path / "m.toml"
    fbknee.Model.default("crossed").to_file(path)
    fbknee.Model.default("revolute").to_file(path)
    assert fbknee.Model.from_file(path).knee_kind == "revolute"


# --- bad input: each raises its own subclass of FbkneeError (a ValueError), naming the field.


def test_negative_mass_names_the_field(model_dict):
    model_dict["shin"]["mass"] = -1.0
    with pytest.raises(fbknee.InvalidParameterError, match=r"shin\.mass") as e:
        fbknee.Model.from_dict(model_dict)
    assert isinstance(e.value, ValueError)
    assert (e.value.field, e.value.value) == ("shin.mass", -1.0)
    assert "positive" in e.value.reason


def test_negative_mass_in_toml_names_the_field():
    text = fbknee.Model.default().to_toml().replace("mass = 24.97", "mass = -24.97")
    with pytest.raises(fbknee.InvalidParameterError, match=r"trunk\.mass"):
        fbknee.Model.from_toml(text)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_in_dict_names_the_field(model_dict, bad):
    model_dict["thigh"]["inertia"] = bad
    with pytest.raises(fbknee.InvalidParameterError, match=r"thigh\.inertia") as e:
        fbknee.Model.from_dict(model_dict)
    assert e.value.field == "thigh.inertia"
    assert "finite" in str(e.value)


def test_nan_in_toml_names_the_field():
    text = fbknee.Model.default().to_toml().replace("gravity = 9.81", "gravity = nan")
    with pytest.raises(fbknee.InvalidParameterError, match="gravity") as e:
        fbknee.Model.from_toml(text)
    assert math.isnan(e.value.value)


def test_unknown_field_names_it(model_dict):
    model_dict["shin"]["masss"] = 2.0
    with pytest.raises(fbknee.ParseError, match="masss") as e:
        fbknee.Model.from_dict(model_dict)
    assert e.value.format == "json"


def test_unknown_field_in_toml_names_it():
    text = fbknee.Model.default().to_toml().replace("[shin]", "[shin]\nmasss = 2.0")
    with pytest.raises(fbknee.ParseError, match="masss") as e:
        fbknee.Model.from_toml(text)
    assert e.value.format == "toml"


def test_impossible_four_bar_cannot_assemble(model_dict):
    # d = 0.2 is longer than a + b + c: the loop never closes.
    with pytest.raises(fbknee.CannotAssembleError, match="four-bar") as e:
        fbknee.Model.from_dict(with_knee(model_dict, d=0.2))
    assert isinstance(e.value, ValueError)
    assert e.value.theta == 0.0


def test_impossible_four_bar_names_the_knee_lengths(model_dict):
    with pytest.raises(fbknee.CannotAssembleError, match=r"knee\.(a|b|c|d)"):
        fbknee.Model.from_dict(with_knee(model_dict, d=0.2))


def test_zero_bar_length_names_the_field(model_dict):
    with pytest.raises(fbknee.InvalidParameterError, match=r"knee\.d"):
        fbknee.Model.from_dict(with_knee(model_dict, d=0.0))


def test_unknown_knee_kind():
    with pytest.raises(fbknee.UnknownOptionError, match="knee kind") as e:
        fbknee.Model.default("bogus")
    assert e.value.value == "bogus"
    assert "crossed" in e.value.expected


@pytest.mark.parametrize("fmt", ["toml", "json", "dict"])
def test_unknown_knee_kind_in_a_file(model_dict, fmt):
    bad = with_knee(model_dict, kind="bogus")
    with pytest.raises(fbknee.ParseError, match="bogus") as e:
        if fmt == "toml":
            fbknee.Model.from_toml(
                fbknee.Model.default().to_toml().replace('"crossed"', '"bogus"')
            )
        elif fmt == "json":
            import json

            fbknee.Model.from_json(json.dumps(bad))
        else:
            fbknee.Model.from_dict(bad)
    assert "crossed" in str(e.value)  # the message lists the known kinds


def test_syntax_error_is_a_parse_error():
    with pytest.raises(fbknee.ParseError):
        fbknee.Model.from_toml("gravity = = 9.81")
    with pytest.raises(fbknee.ParseError):
        fbknee.Model.from_json("{")


def test_missing_file_is_an_io_error_and_an_os_error(tmp_path):
    path = tmp_path / "missing.toml"
    with pytest.raises(fbknee.IoError) as e:
        fbknee.Model.from_file(path)
    assert isinstance(e.value, OSError)
    assert isinstance(e.value, fbknee.FbkneeError)
    assert isinstance(e.value, ValueError)
    assert e.value.path == str(path)


def test_writing_into_a_missing_folder_is_an_io_error(tmp_path):
    with pytest.raises(OSError):
        fbknee.Model.default().to_file(tmp_path / "no" / "such" / "m.toml")


def test_from_dict_wants_a_dict():
    with pytest.raises(TypeError):
        fbknee.Model.from_dict("gravity = 9.81")


def test_exception_hierarchy():
    subclasses = [
        fbknee.InvalidParameterError,
        fbknee.ParseError,
        fbknee.IoError,
        fbknee.CannotAssembleError,
        fbknee.OutOfReachError,
        fbknee.DimensionError,
        fbknee.NotFiniteError,
        fbknee.NotConvergedError,
        fbknee.SingularError,
        fbknee.UnknownOptionError,
    ]
    assert issubclass(fbknee.FbkneeError, ValueError)
    for cls in subclasses:
        assert issubclass(cls, fbknee.FbkneeError), cls
        assert cls.__module__ == "fbknee", cls
        assert cls.__doc__, cls
    assert issubclass(fbknee.IoError, OSError)


def test_version():
    assert isinstance(fbknee.__version__, str)
    assert fbknee.__version__.count(".") == 2


def test_pathlike_is_accepted(tmp_path):
    class P(os.PathLike):
        def __fspath__(self):
            return str(tmp_path / "m.json")

    fbknee.Model.default().to_file(P())
    assert fbknee.Model.from_file(pathlib.Path(P())) == fbknee.Model.default()


def test_heel_strike_defaults_to_impact_and_is_optional_in_files():
    d = fbknee.Model.default().to_dict()
    assert d["run"]["heel_strike"] == "impact"
    del d["run"]["heel_strike"]  # files written before the field existed still load
    assert fbknee.Model.from_dict(d) == fbknee.Model.default()
    text = fbknee.Model.default().to_toml()
    assert 'heel_strike = "impact"' in text
    old = text.replace('heel_strike = "impact"\n', "")
    assert fbknee.Model.from_toml(old) == fbknee.Model.default()


def test_heel_strike_at_rest_round_trips_and_changes_the_gait_rows(model_dict):
    model_dict["run"]["heel_strike"] = "at_rest"
    m = fbknee.Model.from_dict(model_dict)
    assert fbknee.Model.from_toml(m.to_toml()) == m
    assert m != fbknee.Model.default()
    rest = fbknee.Gait(gait=2, model=m)
    impact = fbknee.Gait(gait=2)
    names = [n for n, _, _ in rest.constraint_names(rest.initial_guess())]
    assert "heel_impact.heel2_vx+" in names and "heel_impact.heel2_vy-" in names
    assert not any(n.startswith("heel_impact.flat1") for n in names)
    assert impact.n_constraints == rest.n_constraints + 3
    # gait 1 has no heel strike: the setting changes nothing there
    assert fbknee.Gait(gait=1, model=m).n_constraints == fbknee.Gait(gait=1).n_constraints


@pytest.mark.parametrize("fmt", ["toml", "dict"])
def test_unknown_heel_strike_is_a_parse_error(model_dict, fmt):
    with pytest.raises(fbknee.ParseError, match="bogus") as e:
        if fmt == "toml":
            fbknee.Model.from_toml(
                fbknee.Model.default().to_toml().replace('"impact"', '"bogus"')
            )
        else:
            model_dict["run"]["heel_strike"] = "bogus"
            fbknee.Model.from_dict(model_dict)
    assert "at_rest" in str(e.value)
