"""The ``servo-cli`` command line: parses, calls library functions, prints.

Exit status: 0 success, 1 failure (one line on stderr; ``--debug`` shows the traceback),
2 usage error, 130 interrupted (SIGINT), 143 terminated (SIGTERM).
"""
from __future__ import annotations

import sys

import click

from servo_cli.cli.bode import bode_command
from servo_cli.cli.export_firmware import export_firmware_command
from servo_cli.cli.identify import identify_command
from servo_cli.cli.import_ import import_command
from servo_cli.cli.info import info
from servo_cli.cli.options import log_damage_warnings
from servo_cli.cli.plot import plot
from servo_cli.cli.replay import replay_command
from servo_cli.cli.simulate import simulate
from servo_cli.cli.sweep import sweep_command
from servo_cli.cli.twin import twin_command
from servo_cli.common import interrupts
from servo_cli.common.errors import ServoCliError
from servo_cli.common.redact import redact_text
from servo_cli.log.errors import one_line


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(package_name="servo-uio", prog_name="servo-cli")
@click.option("--debug", is_flag=True, help="Show Python tracebacks on errors.")
@click.pass_context
def cli(ctx: click.Context, debug: bool) -> None:
    """Disturbance observers for servo motion control: simulate, log, plot and replay.

    \b
    Examples:
      servo-cli simulate                       # the paper's Fig. 1 study -> paper-fig1.mcap
      servo-cli simulate --scenario drive-10khz --estimator eso -o drive.mcap
      servo-cli info paper-fig1.mcap
      servo-cli plot paper-fig1.mcap -o fig1.png
      servo-cli replay paper-fig1.mcap --estimator uio -o estimates.csv
      servo-cli import data/emps/DATA_EMPS.mat --emps -o emps.mcap
      servo-cli identify emps.mcap -o emps-model.toml   # the axis model from a log
      servo-cli export-firmware emps-model.toml -o axis_model.hpp   # the model for a firmware
    """
    ctx.ensure_object(dict)
    ctx.obj["debug"] = debug


cli.add_command(simulate)
cli.add_command(info)
cli.add_command(plot)
cli.add_command(replay_command, name="replay")
cli.add_command(import_command, name="import")
cli.add_command(sweep_command, name="sweep")
cli.add_command(bode_command, name="bode")
cli.add_command(identify_command, name="identify")
cli.add_command(export_firmware_command, name="export-firmware")
cli.add_command(twin_command, name="twin")


def main(argv: list[str] | None = None) -> int:
    """Entry point: runs the CLI, turning known failures into one line and exit status 1
    (130 on Ctrl-C, 143 on SIGTERM: docs/errors.md, "Interrupts")."""
    previous = interrupts.install()  # SIGTERM unwinds like Ctrl-C: staging files removed, uploads aborted
    try:
        return _main(argv)
    finally:
        interrupts.restore(previous)


def _main(argv: list[str] | None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args
    try:
        with log_damage_warnings():  # a truncated log: one warning line, then go on
            # not cli.main(): it turns Ctrl-C into click's "Aborted." (exit 1)
            with cli.make_context("servo-cli", args) as ctx:
                code = cli.invoke(ctx)
        if isinstance(code, int) and code:  # a command's ctx.exit(1) (e.g. info --check)
            return code
    except click.exceptions.Abort as exc:
        if isinstance(exc.__cause__ or exc.__context__, KeyboardInterrupt):
            cause = exc.__cause__ or exc.__context__
            click.echo(interrupts.message(cause), err=True)
            return interrupts.exit_status(cause)
        click.echo("Aborted.", err=True)
        return 1
    except click.ClickException as exc:
        exc.show()
        return exc.exit_code
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except (ServoCliError, ValueError, OSError, KeyError) as exc:
        if debug:
            raise
        if isinstance(exc, KeyError):
            message = f"missing {exc}"
        elif isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
            # "run.mcap: No such file or directory", like every other message: the file first
            names = exc.filename if exc.filename2 is None else f"{exc.filename} -> {exc.filename2}"
            message = f"{names}: {exc.strerror}"
        else:
            message = str(exc)
        click.echo(f"error: {one_line(redact_text(message))}", err=True)  # no URL's secrets, one line
        return 1
    except KeyboardInterrupt as exc:  # Ctrl-C (130) or SIGTERM (143)
        click.echo(interrupts.message(exc), err=True)
        return interrupts.exit_status(exc)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
