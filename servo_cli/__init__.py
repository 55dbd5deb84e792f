"""servo-uio: disturbance observers for servo motion control.

The numerics live in the header-only C++ core (``cpp/include/servo_uio``); this package exposes
it through the private extension ``servo_cli._core`` and adds scenarios, MCAP logs, replay and
the ``servo-cli`` command line.

Per-step estimators (double precision), each with ``step``, ``run`` (batch, in C++), ``reset``:

>>> from servo_cli import Uio
>>> uio = Uio(a=-123.0, b=0.69, k=1e-3, dt=1e-5)
>>> uio.step(position=0.0, velocity=0.0, voltage=0.0)
0.0
"""
import os as _os


def _locate_extension() -> None:
    """Makes ``servo_cli._core`` importable when these sources shadow an installed copy.

    Run from a checkout's root after a non-editable ``pip install .``, ``import servo_cli``
    finds the sources (the current folder comes first on ``sys.path``) but the compiled
    extension is only in the installed package: its folder is then added to this package's
    ``__path__`` (the sources stay first). With no built extension anywhere, the import fails
    with one line that says what to run. ``importlib.metadata`` (slow to import) is only
    imported in that case.
    """
    import importlib.util

    if importlib.util.find_spec(__name__ + "._core") is not None:
        return
    from importlib import metadata
    from importlib.machinery import EXTENSION_SUFFIXES

    names = {"_core" + suffix for suffix in EXTENSION_SUFFIXES}
    for dist in metadata.distributions(name="servo-uio"):
        for file in dist.files or ():
            if len(file.parts) == 2 and file.parts[0] == __name__ and file.name in names:
                found = _os.fspath(dist.locate_file(file))
                if _os.path.isfile(found):
                    __path__.append(_os.path.dirname(found))
                    return
    raise ImportError("servo_cli._core (the C++ extension) is not built: in the checkout, run "
                      "pip install -e \".[test]\" (CONTRIBUTING.md)")


_locate_extension()

ESTIMATORS = ("uio", "eso", "ndo", "smo")
"""The four estimators of F, in the paper's order."""

#: The public API, imported on first use (module ``__getattr__``, PEP 562): ``import servo_cli``
#: (and so every ``servo-cli`` command) stays light; ``servo_cli.Uio`` imports the extension.
_LAZY = {
    "ClosedLoop": "servo_cli._core",
    "ClosedLoopParams": "servo_cli._core",
    "ControlTerms": "servo_cli._core",
    "Eso": "servo_cli._core",
    "Ndo": "servo_cli._core",
    "Smo": "servo_cli._core",
    "TrackingController": "servo_cli._core",
    "Uio": "servo_cli._core",
    "UioPosition": "servo_cli._core",
    "EstimatorMetrics": "servo_cli.sim.metrics",
    "Metrics": "servo_cli.sim.metrics",
    "compute_metrics": "servo_cli.sim.metrics",
    "SCENARIOS": "servo_cli.sim.scenario",
    "Scenario": "servo_cli.sim.scenario",
    "scenario_by_name": "servo_cli.sim.scenario",
    "SimulationResult": "servo_cli.sim.simulation",
    "simulate": "servo_cli.sim.simulation",
}


#: The extension and the stages, as attributes (``servo_cli._core``) once the package is imported.
_SUBMODULES = ("_core", "common", "log", "sim", "replay", "identify", "twin", "tune", "export", "cli")


def __getattr__(name: str):
    import importlib

    if name == "__version__":
        from servo_cli._core import __version__ as value
    elif name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(f"{__name__}.{name}")
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value  # once imported, a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | {"__version__"})


__all__ = [
    "ClosedLoop",
    "ClosedLoopParams",
    "ControlTerms",
    "ESTIMATORS",
    "Eso",
    "EstimatorMetrics",
    "Metrics",
    "Ndo",
    "SCENARIOS",
    "Scenario",
    "SimulationResult",
    "Smo",
    "TrackingController",
    "Uio",
    "UioPosition",
    "compute_metrics",
    "scenario_by_name",
    "simulate",
]
