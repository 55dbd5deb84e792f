"""CLI start-up (issue 25): ``servo-cli --help`` imports no command, ``servo-cli info LOG`` only
what info needs, ``import servo_cli`` is light; the group's table of short helps agrees with
each command's own help. Module sets are checked in a fresh interpreter (no timing asserts:
benchmarks/bench_startup.py measures the times)."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import click

from servo_cli.cli.app import COMMANDS, cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LOG = os.path.join(ROOT, "logs", "emps.mcap")

#: Third-party packages no start-up path needs (top-level names).
HEAVY = ("matplotlib", "scipy", "pyarrow", "fsspec", "dask", "distributed", "mcap", "mcap_ros2", "pandas",
         "yaml", "s3fs")
#: Stages above log, which neither --help nor info needs.
HIGH_STAGES = ("servo_cli.sim", "servo_cli.replay", "servo_cli.identify", "servo_cli.tune", "servo_cli.export")


def _package_root() -> str:
    """The folder holding the ``servo_cli`` that has its extension built in, as a user's
    installation does: the source tree in a development set-up (the extension copied into it),
    site-packages when the package is installed (CI: the source tree there has no extension, and
    ``servo_cli`` run from it looks for the installed one through ``importlib.metadata``, which a
    user's installation never does)."""
    from servo_cli import _core

    return os.path.dirname(os.path.dirname(os.path.abspath(_core.__file__)))


def _modules_after(code: str) -> set[str]:
    """The modules a fresh interpreter holds after running ``code`` (the last stdout line), with
    the package as a user's installation has it (:func:`_package_root`), run outside the tree."""
    script = code + "\nimport sys, json\nprint()\nprint(json.dumps(sorted(sys.modules)))\n"
    env = dict(os.environ, PYTHONPATH=_package_root() + os.pathsep + os.environ.get("PYTHONPATH", ""))
    done = subprocess.run([sys.executable, "-c", script], cwd=os.path.dirname(LOG), env=env, capture_output=True,
                          text=True, check=True)
    return set(json.loads(done.stdout.strip().splitlines()[-1]))


def _run_cli(*args: str) -> str:
    return f"from servo_cli.cli.app import main\ncode = main({list(args)!r})\nassert code == 0, code\n"


def _heavy(modules: set[str]) -> list[str]:
    return sorted(m for m in modules if m.split(".")[0] in HEAVY or m.startswith(HIGH_STAGES))


def test_help_imports_no_command_and_no_numerics():
    modules = _modules_after(_run_cli("--help"))
    assert not _heavy(modules)
    assert "numpy" not in modules and "servo_cli._core" not in modules
    commands = sorted(m for m in modules if m.startswith("servo_cli.cli.") and m not in
                      ("servo_cli.cli.app", "servo_cli.cli.lazy", "servo_cli.cli.options"))
    assert commands == []


def test_info_imports_only_the_log_stage():
    modules = _modules_after(_run_cli("info", LOG))
    assert not _heavy(modules)
    assert "servo_cli.cli.info" in modules and "servo_cli.log.reader" in modules
    # the summary needs no decompression, no process pool, no random temporary names
    assert not {"zstandard", "multiprocessing", "concurrent.futures", "secrets", "tempfile"} & modules
    others = {target.split(":")[0] for name, (target, _) in COMMANDS.items() if name != "info"}
    assert not others & modules


def test_one_command_help_imports_that_command_only():
    modules = _modules_after(_run_cli("export-firmware", "--help"))
    assert "servo_cli.cli.export_firmware" in modules
    assert not {"servo_cli.cli.replay", "servo_cli.cli.identify", "servo_cli.cli.plot"} & modules
    assert "matplotlib" not in modules


def test_import_servo_cli_is_light_and_the_api_is_there():
    modules = _modules_after("import servo_cli\nassert 'Uio' in dir(servo_cli)")
    assert "numpy" not in modules and "servo_cli._core" not in modules
    modules = _modules_after("import servo_cli\nu = servo_cli.Uio(a=-1.0, b=1.0, k=1e-3, dt=1e-4)\n"
                             "assert servo_cli.__version__ and servo_cli.SCENARIOS and servo_cli.simulate")
    assert "servo_cli._core" in modules and "servo_cli.sim.simulation" in modules


def test_table_short_help_is_each_commands_own_first_line():
    assert set(COMMANDS) == set(cli.list_commands(click.Context(cli)))
    for name, (target, short) in COMMANDS.items():
        command = COMMANDS[name].load()
        assert command.name is not None
        assert short == command.help.strip().splitlines()[0], name


def test_help_lists_the_commands_as_click_would():
    """The lazy listing prints what click's own Group prints with every command imported."""
    eager = click.Group("servo-cli", commands={name: entry.load() for name, entry in COMMANDS.items()})
    ctx = click.Context(cli, info_name="servo-cli")
    lazy_text, eager_text = click.HelpFormatter(width=100), click.HelpFormatter(width=100)
    fresh = type(cli)(name="servo-cli", lazy_commands=COMMANDS)
    fresh.format_commands(ctx, lazy_text)
    click.Group.format_commands(eager, click.Context(eager, info_name="servo-cli"), eager_text)
    assert lazy_text.getvalue() == eager_text.getvalue()
    assert all(name in lazy_text.getvalue() for name in COMMANDS)


def test_commands_mapping_loads_on_access():
    fresh = type(cli)(name="servo-cli", lazy_commands=COMMANDS)
    assert "replay" in fresh.commands and "nonsense" not in fresh.commands
    assert fresh.get_command(click.Context(fresh), "nonsense") is None
    from servo_cli.cli.replay import replay_command

    assert fresh.commands["replay"] is replay_command
    assert len(fresh.commands) == len(COMMANDS)
