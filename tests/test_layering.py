"""Import layering (docs/architecture.md): a stage imports only itself and lower stages.

Order, lowest first: ``common < log < sim < replay < identify < twin < tune < export < cli``. The extension
``servo_cli._core`` is below every stage (anyone may import it); ``servo_cli/__init__.py`` (the
public API) and ``servo_cli/__main__.py`` are above every stage (nothing may import the bare
package ``servo_cli``, since its ``__init__`` imports the stages). Library code (everything but
``servo_cli/cli/``) never imports click.

The check reads every module's source with :mod:`ast` (nothing is imported), so it sees imports
inside functions, ``try`` blocks and ``if TYPE_CHECKING``, and resolves relative imports
against the module's own package.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "servo_cli"
STAGES = ("common", "log", "sim", "replay", "identify", "twin", "tune", "export", "cli")
RANK = {name: i for i, name in enumerate(STAGES)}
BOTTOM = -1  # servo_cli._core
TOP = len(STAGES)  # servo_cli itself, servo_cli.__main__


def module_name(path: Path, root: Path = PACKAGE) -> str:
    """``servo_cli/log/reader.py`` -> ``servo_cli.log.reader``; a package's ``__init__`` is the package."""
    parts = ["servo_cli", *path.relative_to(root).with_suffix("").parts]
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def rank_of(module: str) -> int:
    """The stage rank of a name of the package: ``servo_cli.sim.x`` -> rank of sim,
    ``servo_cli._core`` -> bottom, ``servo_cli``, ``servo_cli.__main__`` and any other name
    straight under the package (``from servo_cli import simulate``: the public API) -> top."""
    parts = module.split(".")
    if len(parts) > 1 and parts[1] == "_core":
        return BOTTOM
    if len(parts) > 1 and parts[1] in RANK:
        return RANK[parts[1]]
    return TOP


def imported_modules(source: str, module: str, is_package: bool) -> list[tuple[int, str]]:
    """Every module a source imports, as ``(line, absolute name)``; ``from X import a, b`` gives
    ``X.a`` and ``X.b`` (a name may be a submodule) as well as ``X``."""
    package = module if is_package else module.rpartition(".")[0]
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.extend((node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package.split(".")
                base_parts = base_parts[: len(base_parts) - (node.level - 1)]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            if node.module and base != "servo_cli":  # from servo_cli import x: x decides
                found.append((node.lineno, base))
            found.extend((node.lineno, f"{base}.{alias.name}") for alias in node.names if alias.name != "*")
        elif isinstance(node, ast.Call) and _is_dynamic_import(node):
            found.append((node.lineno, node.args[0].value))
    return found


def _is_dynamic_import(node: ast.Call) -> bool:
    """``importlib.import_module("servo_cli.x")`` or ``__import__("servo_cli.x")`` with a literal."""
    func = node.func
    named = (isinstance(func, ast.Name) and func.id in ("__import__", "import_module")) or (
        isinstance(func, ast.Attribute) and func.attr == "import_module")
    return named and bool(node.args) and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)


def violations(source: str, module: str, is_package: bool = False) -> list[str]:
    """The layering rules broken by one module's source, one message each."""
    own = rank_of(module)
    library = own < RANK["cli"]
    problems = []
    for line, name in imported_modules(source, module, is_package):
        top = name.split(".")[0]
        if top == "click" and library:
            problems.append(f"{module}:{line}: library code imports click")
        if top != "servo_cli":
            continue
        target = rank_of(name)
        if target == TOP and own < TOP:
            problems.append(f"{module}:{line}: imports {name} from the top package (the public API)")
        elif target > own:
            problems.append(f"{module}:{line}: imports {name} (a higher stage)")
    return problems


def package_modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


# ------------------------------------------------------------------------------- the package

def test_every_module_is_in_a_stage():
    """A new module straight under servo_cli/ (beside the stages) must be placed in one."""
    for path in package_modules():
        parts = module_name(path).split(".")
        assert len(parts) == 1 or parts[1] in (*STAGES, "_core", "__main__"), (
            f"{path}: not in a stage ({', '.join(STAGES)}); see docs/architecture.md")


def test_stages_are_the_subpackages():
    subpackages = sorted(p.parent.name for p in PACKAGE.glob("*/__init__.py"))
    assert subpackages == sorted(STAGES)


@pytest.mark.parametrize("path", package_modules(), ids=lambda p: module_name(p))
def test_no_module_imports_a_higher_stage_or_click(path):
    source = path.read_text(encoding="utf-8")
    assert violations(source, module_name(path), path.name == "__init__.py") == []


def test_the_check_sees_the_package_imports():
    """The walk finds real imports (a check that finds nothing would pass vacuously)."""
    src = (PACKAGE / "sim" / "simulation_log.py").read_text(encoding="utf-8")
    names = {name for _, name in imported_modules(src, "servo_cli.sim.simulation_log", False)}
    assert any(name.startswith("servo_cli.log") for name in names)
    app = (PACKAGE / "cli" / "app.py").read_text(encoding="utf-8")
    assert "click" in {name for _, name in imported_modules(app, "servo_cli.cli.app", False)}


# ------------------------------------------------------------------------------- synthetic sources

def test_catches_an_absolute_import_of_a_higher_stage():
    assert violations("from servo_cli.replay.pipeline import replay\n", "servo_cli.log.reader") == [
        "servo_cli.log.reader:1: imports servo_cli.replay.pipeline (a higher stage)",
        "servo_cli.log.reader:1: imports servo_cli.replay.pipeline.replay (a higher stage)",
    ]
    assert violations("import servo_cli.tune.sweep as s\n", "servo_cli.sim.metrics")


def test_catches_a_function_level_import():
    source = "def f():\n    if True:\n        from servo_cli.cli.app import main\n    return main\n"
    assert violations(source, "servo_cli.tune.plots") == [
        "servo_cli.tune.plots:3: imports servo_cli.cli.app (a higher stage)",
        "servo_cli.tune.plots:3: imports servo_cli.cli.app.main (a higher stage)",
    ]


def test_catches_relative_imports():
    # from a module: "." is its package, ".." the package above
    assert violations("from ..sim import simulation\n", "servo_cli.log.reader")
    assert violations("from .. import tune\n", "servo_cli.replay.pipeline") == [
        "servo_cli.replay.pipeline:1: imports servo_cli.tune (a higher stage)"]
    # from a package's __init__: "." is the package itself
    assert violations("from .reader import LogReader\n", "servo_cli.log", is_package=True) == []
    assert violations("from ..cli import main\n", "servo_cli.common", is_package=True)
    # the same relative import is fine from a higher stage
    assert violations("from ..sim import simulation\n", "servo_cli.tune.sweep") == []
    # export (after tune) may use tune, not cli; tune may not use export
    assert violations("from ..tune import k_model\n", "servo_cli.export.firmware_header") == []
    assert violations("from ..export import firmware_header\n", "servo_cli.tune.sweep")
    assert violations("from servo_cli.cli.app import main\n", "servo_cli.export.firmware_header")


def test_catches_the_bare_package_and_dynamic_imports():
    assert violations("import servo_cli\n", "servo_cli.sim.fig1") == [
        "servo_cli.sim.fig1:1: imports servo_cli from the top package (the public API)"]
    assert violations("from servo_cli import simulate\n", "servo_cli.common.config")
    assert violations("from .. import SCENARIOS\n", "servo_cli.tune.sweep")
    assert violations("from servo_cli import _core, common\n", "servo_cli.log.reader") == []
    assert violations("from servo_cli import replay\n", "servo_cli.log.reader") == [
        "servo_cli.log.reader:1: imports servo_cli.replay (a higher stage)"]
    assert violations("import importlib\nm = importlib.import_module('servo_cli.tune.bode')\n",
                      "servo_cli.sim.fig1") == ["servo_cli.sim.fig1:2: imports servo_cli.tune.bode (a higher stage)"]


def test_catches_click_in_library_code_only():
    assert violations("import click\n", "servo_cli.common.outputs") == [
        "servo_cli.common.outputs:1: library code imports click"]
    assert violations("def f():\n    from click import echo\n", "servo_cli.tune.plots")
    assert violations("import click\n", "servo_cli.cli.options") == []


def test_allows_lower_stages_the_extension_and_the_top():
    assert violations("from servo_cli import _core\nfrom servo_cli.common.errors import ServoCliError\n"
                      "from servo_cli.log import LogReader\n", "servo_cli.sim.simulation_log") == []
    assert violations("from servo_cli.cli.app import main\n", "servo_cli.__main__") == []
    assert violations("from servo_cli.sim.simulation import simulate\n", "servo_cli", is_package=True) == []
    assert violations("import numpy\nfrom os import path\n", "servo_cli.common.config") == []


def test_ranks():
    assert [rank_of(f"servo_cli.{stage}.x") for stage in STAGES] == list(range(len(STAGES)))
    assert rank_of("servo_cli._core") == BOTTOM < rank_of("servo_cli.common") == 0
    assert rank_of("servo_cli") == rank_of("servo_cli.__main__") == rank_of("servo_cli.simulate") == TOP
