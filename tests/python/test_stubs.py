"""The type stubs (python/fbknee/_fbknee.pyi) against the native module, both ways: every
public name, class member, property and static method of one exists in the other, with the
same parameters, and every public callable has a docstring."""

import ast
import inspect
from pathlib import Path

import pytest

import fbknee
from fbknee import _fbknee

STUB = Path(fbknee.__file__).with_name("_fbknee.pyi")

# Names of the package defined in pure Python (not in the native module), stubbed in
# their own module's .pyi.
PURE_PYTHON = {"sweep": "sweep", "sweep_to_array": "sweep"}


def stub_tree():
    return ast.parse(STUB.read_text())


def public(name):
    return not name.startswith("_")


def stub_top_level():
    """Public top-level names of the stub: {name: node}."""
    out = {}
    for node in stub_tree().body:
        if isinstance(node, (ast.ClassDef, ast.FunctionDef)):
            out[node.name] = node
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out[node.target.id] = node
        elif isinstance(node, ast.Assign):
            for t in node.targets:
                if isinstance(t, ast.Name):
                    out[t.id] = node
    return {k: v for k, v in out.items() if public(k) or k == "__version__"}


def stub_classes():
    return {k: v for k, v in stub_top_level().items() if isinstance(v, ast.ClassDef)}


def decorators(fn):
    return {d.id for d in fn.decorator_list if isinstance(d, ast.Name)}


def module_names():
    names = {n for n in dir(_fbknee) if public(n)}
    return names | {"__version__"}


def test_stubs_ship_with_the_package():
    assert STUB.is_file()
    assert STUB.with_name("py.typed").is_file()


def test_every_stub_name_is_in_the_module_and_vice_versa():
    assert set(stub_top_level()) == module_names()


def test_package_reexports_the_module():
    assert set(fbknee.__all__) - set(PURE_PYTHON) == module_names()
    for name in fbknee.__all__:
        if name not in PURE_PYTHON:
            assert getattr(fbknee, name) is getattr(_fbknee, name)


def test_pure_python_names_are_stubbed():
    for name, module in PURE_PYTHON.items():
        assert name in fbknee.__all__
        stub = STUB.with_name(f"{module}.pyi")
        assert stub.is_file(), stub
        defined = {
            n.name for n in ast.parse(stub.read_text()).body if isinstance(n, ast.FunctionDef)
        }
        assert getattr(fbknee, name).__name__ in defined, name


@pytest.mark.parametrize("name", sorted(stub_classes()))
def test_class_bases(name):
    node = stub_classes()[name]
    stub_bases = [ast.unparse(b) for b in node.bases] or ["object"]
    real = getattr(_fbknee, name)
    assert [b.__name__ for b in real.__bases__] == stub_bases


@pytest.mark.parametrize("name", sorted(stub_classes()))
def test_class_members_match(name):
    node = stub_classes()[name]
    cls = getattr(_fbknee, name)
    if issubclass(cls, BaseException):
        # Exceptions: the stub lists the attributes set on raised instances; nothing else
        # of their own is defined.
        assert all(isinstance(n, (ast.AnnAssign, ast.Expr)) for n in node.body)
        return
    members = {n.name: n for n in node.body if isinstance(n, ast.FunctionDef)}
    own = {k for k in vars(cls) if public(k)}
    assert {k for k in members if public(k)} == own
    for member, fn in members.items():
        attr = inspect.getattr_static(cls, member)
        if "property" in decorators(fn):
            assert type(attr).__name__ == "getset_descriptor", member
        elif "staticmethod" in decorators(fn):
            assert isinstance(attr, staticmethod), member
        elif public(member):
            assert callable(attr) and not isinstance(attr, staticmethod), member
        assert member in vars(cls), member


def stub_params(fn):
    args = fn.args
    names = [a.arg for a in args.posonlyargs + args.args + args.kwonlyargs]
    return [n for n in names if n not in ("self", "cls")]


def real_params(obj):
    return [
        p.name
        for p in inspect.signature(obj).parameters.values()
        if p.name != "self"
    ]


@pytest.mark.parametrize("name", ["Model", "FourBar"])
def test_signatures_match(name):
    cls = getattr(_fbknee, name)
    for fn in stub_classes()[name].body:
        if not isinstance(fn, ast.FunctionDef) or fn.name in ("__eq__", "__repr__"):
            continue
        if "property" in decorators(fn):
            continue
        real = cls if fn.name == "__new__" else getattr(cls, fn.name)
        assert stub_params(fn) == real_params(real), f"{name}.{fn.name}"
        defaults = [ast.literal_eval(d) for d in fn.args.defaults]
        real_defaults = [
            p.default
            for p in inspect.signature(real).parameters.values()
            if p.default is not inspect.Parameter.empty
        ]
        assert defaults == real_defaults, f"{name}.{fn.name}"


@pytest.mark.parametrize("name", ["Model", "FourBar"])
def test_every_public_member_has_a_docstring(name):
    cls = getattr(_fbknee, name)
    assert cls.__doc__ and len(cls.__doc__) > 40
    for member in vars(cls):
        if public(member):
            doc = inspect.getdoc(getattr(cls, member))
            assert doc and len(doc) > 10, f"{name}.{member}"
