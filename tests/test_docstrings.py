"""Every public name has a docstring (the API reference, docs/api/python.md, is built from them).

Public names: what ``servo_cli`` exports (``__all__``) and what each stage's ``__init__``
exports, and the public methods and properties of the classes among them. Classes need their
own docstring (not one inherited, nor the signature a dataclass makes up); data (constants,
tables) needs an attribute docstring or a ``#:`` comment where it is assigned, or a mention in
the exporting package's docstring. The estimator, controller and closed-loop classes state
their equation (its number in the paper and a formula) and their parameters' units.
"""
from __future__ import annotations

import ast
import importlib
import inspect
from pathlib import Path

import click
import pytest

import servo_cli

PACKAGE = Path(servo_cli.__file__).resolve().parent
STAGES = ("common", "log", "sim", "replay", "identify", "tune", "cli")

#: Members known to lack a docstring, in files another branch is rewriting (remove when fixed;
#: the test fails if one gets a docstring, so this list cannot go stale).
KNOWN_MISSING = {
    "servo_cli.replay.ReplayResult.as_dict": "servo_cli/replay/pipeline.py is being split elsewhere",
}


def exporting_modules():
    yield servo_cli
    for stage in STAGES:
        yield importlib.import_module(f"servo_cli.{stage}")


def public_names():
    for module in exporting_modules():
        for name in getattr(module, "__all__", ()):
            yield module, name


def _signature_only(doc: str, name: str) -> bool:
    """pybind11 makes ``name(self: ...) -> T`` up for a function bound without a docstring."""
    lines = [line for line in doc.strip().splitlines() if line.strip()]
    return len(lines) == 1 and lines[0].startswith(f"{name}(")


def _own_class_doc(cls: type) -> str:
    doc = cls.__dict__.get("__doc__") or ""
    if doc.startswith(f"{cls.__name__}("):  # what @dataclass writes when there is none
        return ""
    return doc.strip()


def _attribute_docs(path: Path) -> dict[str, str]:
    """Docs of a module's top-level assignments: a string statement after the assignment, or
    ``#:`` comment lines right above it (the two forms autodoc reads)."""
    source = path.read_text(encoding="utf-8")
    lines = source.splitlines()
    body = ast.parse(source).body
    docs = {}
    for i, node in enumerate(body):
        targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(node, ast.AnnAssign) else []
        names = [t.id for t in targets if isinstance(t, ast.Name)]
        if not names:
            continue
        doc = ""
        nxt = body[i + 1] if i + 1 < len(body) else None
        if isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant) and isinstance(nxt.value.value, str):
            doc = nxt.value.value
        comments = []
        j = node.lineno - 2
        while j >= 0 and lines[j].lstrip().startswith("#:"):
            comments.insert(0, lines[j].lstrip()[2:].strip())
            j -= 1
        doc = doc or " ".join(comments)
        for name in names:
            docs[name] = doc.strip()
    return docs


def _source_of(module) -> Path:
    return Path(module.__file__)


def _data_doc(module, name: str) -> str:
    """The doc of data ``name`` exported by ``module``: where it is assigned (following
    ``from X import name``), or a mention in the exporting module's docstring."""
    if f"``{name}``" in (module.__doc__ or ""):
        return module.__doc__
    lazy = getattr(module, "_LAZY", {})  # a package's names imported on first use (PEP 562)
    if lazy.get(name):
        return _data_doc(importlib.import_module(lazy[name]), name)
    path = _source_of(module)
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.ImportFrom) and node.module and any(a.name == name for a in node.names):
            return _data_doc(importlib.import_module(node.module), name)
    return _attribute_docs(path).get(name, "")


def doc_of(module, name: str) -> str:
    obj = getattr(module, name)
    if isinstance(obj, click.Command):
        return (obj.help or "").strip()
    if inspect.isclass(obj):
        return _own_class_doc(obj)
    if inspect.ismodule(obj) or inspect.isroutine(obj):
        return (obj.__doc__ or "").strip()
    return _data_doc(module, name)


def class_members():
    seen = set()
    for module, name in public_names():
        cls = getattr(module, name)
        if not inspect.isclass(cls) or cls in seen:
            continue
        seen.add(cls)
        for attr, value in vars(cls).items():
            if attr.startswith("_"):
                continue
            if isinstance(value, (staticmethod, classmethod)):
                value = value.__func__
            if isinstance(value, property) or inspect.isroutine(value) or type(value).__name__ == "instancemethod":
                yield f"{module.__name__}.{name}.{attr}", cls, attr


# ------------------------------------------------------------------------------- the tests

@pytest.mark.parametrize("module", list(exporting_modules()), ids=lambda m: m.__name__)
def test_each_stage_says_what_enters_and_leaves(module):
    doc = (module.__doc__ or "").strip()
    assert len(doc.splitlines()) >= 2, f"{module.__name__}: no docstring (what goes in, what comes out)"


@pytest.mark.parametrize(("module", "name"), list(public_names()), ids=lambda x: getattr(x, "__name__", x))
def test_every_public_name_has_a_docstring(module, name):
    assert doc_of(module, name), f"{module.__name__}.{name} has no docstring"


@pytest.mark.parametrize(("qualname", "cls", "attr"), list(class_members()), ids=lambda x: x if isinstance(x, str) else "")
def test_every_public_member_has_a_docstring(qualname, cls, attr):
    doc = inspect.getdoc(getattr(cls, attr)) or ""
    documented = bool(doc.strip()) and not _signature_only(doc, attr)
    if qualname in KNOWN_MISSING:
        assert not documented, f"{qualname} is documented now: remove it from KNOWN_MISSING"
    else:
        assert documented, f"{qualname} has no docstring"


@pytest.mark.parametrize(("name", "equation"), [
    ("Uio", "(5)"), ("UioPosition", "(ks+1)^2"), ("Eso", "(12)"), ("Ndo", "(14)"), ("Smo", "(16)"),
    ("TrackingController", "(22)"), ("ClosedLoop", "(22)"),
])
def test_the_estimators_and_the_controller_state_their_equation(name, equation):
    doc = _own_class_doc(getattr(servo_cli, name))
    assert equation in doc and "=" in doc, f"{name}: the docstring should give {equation} and its formula"


@pytest.mark.parametrize("name", ["Uio", "UioPosition", "Eso", "Ndo", "Smo"])
def test_the_estimators_parameters_have_units(name):
    cls = getattr(servo_cli, name)
    for attr in ("a", "b", "dt"):
        assert "[" in inspect.getdoc(getattr(cls, attr)), f"{name}.{attr}: no unit"


# ------------------------------------------------------------------------------- the checker itself

def test_the_checker_sees_a_missing_docstring(tmp_path):
    source = ('"""A module."""\n#: documented by a comment\nA = 1\nB = 2\nC = 3\n"""documented after"""\n'
              "def f():\n    pass\n")
    path = tmp_path / "m.py"
    path.write_text(source)
    assert _attribute_docs(path) == {"A": "documented by a comment", "B": "", "C": "documented after"}

    import dataclasses

    @dataclasses.dataclass
    class Bare:
        x: int

    assert _own_class_doc(Bare) == ""
    assert _signature_only("step(self: servo_cli._core.Uio, position: float) -> float\n", "step")
    assert not _signature_only("step(self, x) -> float\n\nAdvances one sample.", "step")
