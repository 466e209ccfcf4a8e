"""The hand-written stubs against the compiled module, both ways.

`rlsysid/_rlsysid.pyi` is compared with what `rlsysid._rlsysid` holds: every public
name of the module (its classes, functions, constants and `__all__`), and of each class
every member in the class's own namespace (methods, static methods, properties, the
protocol methods the binding defines such as `__len__` and `__repr__`, the constructor),
must be declared in the stub with the same kind and the same parameters (names, order,
kind, defaults: from the `__text_signature__` PyO3 writes for each), and the stub must
declare nothing else. A function added to the binding without a stub, or a stub left
after its function is gone or renamed, fails here. `rlsysid/__init__.pyi` is compared
with `rlsysid.__all__` the same way.

Conventions the comparison relies on: names with one leading underscore are the stub's
own (type aliases) and are skipped; a PyO3 constructor (`#[new]`, a `__new__` in the
class's namespace, its signature the class's `__text_signature__`) is declared as
`__init__` in the stub.
"""

from __future__ import annotations

import ast
import inspect
import types
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import pytest

import rlsysid
from rlsysid import _rlsysid

from conftest import ROOT

PKG = ROOT / "python" / "pysrc" / "rlsysid"
STUB = PKG / "_rlsysid.pyi"

# what every class or module has, not the binding's API
CLASS_MACHINERY = {"__doc__", "__module__", "__dict__", "__weakref__", "__text_signature__", "__qualname__"}

# (name, kind, default) of each parameter; `self` is compared by name only (PyO3 makes
# it positional-only, stubs write it plainly)
Param = Tuple[str, str, object]
NO_DEFAULT = "<no default>"


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


# ---- the stub, read with ast ----------------------------------------------------------


def _stub_params(fn: ast.FunctionDef) -> List[Param]:
    a = fn.args
    out: List[Param] = []
    positional = [(p, "POSITIONAL_ONLY") for p in a.posonlyargs] + [(p, "POSITIONAL_OR_KEYWORD") for p in a.args]
    defaults = [NO_DEFAULT] * (len(positional) - len(a.defaults)) + [ast.literal_eval(d) for d in a.defaults]
    for (p, kind), d in zip(positional, defaults):
        out.append((p.arg, kind, d))
    if a.vararg:
        out.append((a.vararg.arg, "VAR_POSITIONAL", NO_DEFAULT))
    for p, d in zip(a.kwonlyargs, a.kw_defaults):
        out.append((p.arg, "KEYWORD_ONLY", NO_DEFAULT if d is None else ast.literal_eval(d)))
    if a.kwarg:
        out.append((a.kwarg.arg, "VAR_KEYWORD", NO_DEFAULT))
    return out


def _stub_kind(fn: ast.FunctionDef) -> str:
    decorators = {d.id for d in fn.decorator_list if isinstance(d, ast.Name)}
    if "property" in decorators:
        return "property"
    if "staticmethod" in decorators:
        return "staticmethod"
    if "classmethod" in decorators:
        return "classmethod"
    return "method"


def _stub_class(node: ast.ClassDef) -> dict:
    members: Dict[str, Tuple[str, Optional[List[Param]]]] = {}
    for item in node.body:
        if isinstance(item, ast.FunctionDef):
            kind = _stub_kind(item)
            name = "__new__" if item.name == "__init__" else item.name
            params = _stub_params(item)
            if name == "__new__":  # the constructor's signature is the class's, without self
                kind, params = "constructor", params[1:]
            members[name] = (kind, None if kind == "property" else params)
        elif isinstance(item, (ast.AnnAssign, ast.Assign)):
            raise AssertionError(f"stub class {node.name} declares an attribute; the binding's are properties")
    bases = [b.id for b in node.bases if isinstance(b, ast.Name)] or ["object"]
    return {"bases": bases, "members": members}


def stub_api(path: Path) -> dict:
    """Name -> what the stub says it is: ("class", {...}), ("function", params) or
    ("constant", type name)."""
    api: dict = {}
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.ClassDef):
            api[node.name] = ("class", _stub_class(node))
        elif isinstance(node, ast.FunctionDef):
            api[node.name] = ("function", _stub_params(node))
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            api[node.target.id] = ("constant", ast.unparse(node.annotation))
        elif isinstance(node, ast.Assign):
            for t in node.targets:
                api[t.id] = ("alias", None)
    return {k: v for k, v in api.items() if not _private(k)}


# ---- the module, read by introspection ------------------------------------------------


def _runtime_params(obj) -> List[Param]:
    sig = inspect.signature(obj)
    return [
        (p.name, p.kind.name, NO_DEFAULT if p.default is inspect.Parameter.empty else p.default)
        for p in sig.parameters.values()
    ]


def _runtime_class(cls: type) -> dict:
    members: Dict[str, Tuple[str, Optional[List[Param]]]] = {}
    for name, value in vars(cls).items():
        if name in CLASS_MACHINERY or _private(name):
            continue
        if name == "__new__":
            members[name] = ("constructor", _runtime_params(cls))
        elif isinstance(value, (property, types.GetSetDescriptorType, types.MemberDescriptorType)):
            members[name] = ("property", None)
        elif isinstance(value, staticmethod):
            members[name] = ("staticmethod", _runtime_params(getattr(cls, name)))
        elif isinstance(value, classmethod) or isinstance(value, types.ClassMethodDescriptorType):
            members[name] = ("classmethod", _runtime_params(getattr(cls, name)))
        else:
            members[name] = ("method", _runtime_params(value))
    return {"bases": [b.__name__ for b in cls.__bases__], "members": members}


def module_api(mod) -> dict:
    names = {n for n in dir(mod) if not n.startswith("_")} | set(getattr(mod, "__all__", ()))
    api: dict = {}
    for name in names:
        value = getattr(mod, name)
        if isinstance(value, type):
            api[name] = ("class", _runtime_class(value))
        elif callable(value):
            api[name] = ("function", _runtime_params(value))
        else:
            api[name] = ("constant", type(value).__name__)
    return api


def _normalised(params: Optional[List[Param]]) -> Optional[List[Param]]:
    if not params:
        return params
    first, *rest = params
    return ([("self", "-", NO_DEFAULT)] if first[0] == "self" else [first]) + rest


def _differences(stub: dict, runtime: dict) -> List[str]:
    out = []
    for name in sorted(set(stub) | set(runtime)):
        if name not in stub:
            out.append(f"{name}: in the module, not in the stub")
            continue
        if name not in runtime:
            out.append(f"{name}: in the stub, not in the module")
            continue
        (skind, sval), (rkind, rval) = stub[name], runtime[name]
        if skind != rkind:
            out.append(f"{name}: a {rkind} in the module, a {skind} in the stub")
        elif skind == "class":
            if sval["bases"] != rval["bases"]:
                out.append(f"{name}: bases {rval['bases']} in the module, {sval['bases']} in the stub")
            for m in sorted(set(sval["members"]) | set(rval["members"])):
                where = f"{name}.{m}"
                if m not in sval["members"]:
                    out.append(f"{where}: in the module, not in the stub")
                elif m not in rval["members"]:
                    out.append(f"{where}: in the stub, not in the module")
                else:
                    (sk, sp), (rk, rp) = sval["members"][m], rval["members"][m]
                    if sk != rk:
                        out.append(f"{where}: a {rk} in the module, a {sk} in the stub")
                    elif _normalised(sp) != _normalised(rp):
                        out.append(f"{where}: parameters {rp} in the module, {sp} in the stub")
        elif skind == "function" and sval != rval:
            out.append(f"{name}: parameters {rval} in the module, {sval} in the stub")
        elif skind == "constant" and sval != rval:
            out.append(f"{name}: a {rval} in the module, annotated {sval} in the stub")
    return out


def test_the_stub_declares_exactly_what_the_module_holds():
    differences = _differences(stub_api(STUB), module_api(_rlsysid))
    assert not differences, "rlsysid/_rlsysid.pyi and the compiled module differ:\n" + "\n".join(differences)


def test_every_callable_of_the_module_has_a_text_signature():
    """The parameter check reads `__text_signature__`; without one it would compare nothing."""
    missing = []
    for name, (kind, value) in module_api(_rlsysid).items():
        if kind == "function":
            assert getattr(_rlsysid, name).__text_signature__, name
        if kind == "class":
            for m, (mk, _) in value["members"].items():
                obj = getattr(_rlsysid, name) if mk == "constructor" else getattr(getattr(_rlsysid, name), m)
                if mk != "property" and not getattr(obj, "__text_signature__", None):
                    missing.append(f"{name}.{m}")
    assert not missing, missing


def test_the_comparison_sees_a_missing_and_a_stray_declaration(tmp_path):
    """The check itself: a stub without `Task.score` and with a `Task.scores`, and a stray
    function, are each reported."""
    text = STUB.read_text(encoding="utf-8")
    text = text.replace("def score(", "def scores(") + "\ndef not_in_the_module(x: int) -> None: ...\n"
    text = text.replace("def load(path: ", "def load(path, extra: int, /, p: ")
    altered = tmp_path / "altered.pyi"
    altered.write_text(text, encoding="utf-8")
    found = "\n".join(_differences(stub_api(altered), module_api(_rlsysid)))
    assert "Task.score: in the module, not in the stub" in found
    assert "Task.scores: in the stub, not in the module" in found
    assert "not_in_the_module: in the stub, not in the module" in found
    assert "load: parameters" in found


def _package_stub_names(path: Path) -> set:
    names = set()
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.ImportFrom) and node.module == "_rlsysid":
            names |= {a.asname or a.name for a in node.names}
        elif isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
    return {n for n in names if not _private(n)}


def test_the_package_stub_declares_the_package_all():
    declared = _package_stub_names(PKG / "__init__.pyi")
    assert declared == set(rlsysid.__all__), (
        f"in __all__, not in __init__.pyi: {sorted(set(rlsysid.__all__) - declared)}; "
        f"in __init__.pyi, not in __all__: {sorted(declared - set(rlsysid.__all__))}"
    )
    for name in declared:
        assert hasattr(rlsysid, name), name


@pytest.mark.parametrize("name", ["Model", "Task", "ModelStepper"])
def test_classes_are_the_compiled_ones(name):
    """The stub is of the extension module the package re-exports, not of a Python copy."""
    assert getattr(rlsysid, name) is getattr(_rlsysid, name)
    assert getattr(_rlsysid, name).__module__ == "rlsysid._rlsysid"
