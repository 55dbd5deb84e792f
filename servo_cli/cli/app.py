"""The ``servo-cli`` command line: parses, calls library functions, prints.

Exit status: 0 success, 1 failure (one line on stderr; ``--debug`` shows the traceback),
2 usage error, 130 interrupted (SIGINT), 143 terminated (SIGTERM).
"""
from __future__ import annotations

import sys

import click

from servo_cli.cli.lazy import LazyCommand, LazyGroup
from servo_cli.cli.options import log_damage_warnings
from servo_cli.common import interrupts
from servo_cli.common.errors import ServoCliError
from servo_cli.common.redact import redact_text
from servo_cli.log.errors import one_line

#: The commands: where each lives and its short help (the first line of its own help; a test
#: checks they agree). A command is imported when it runs, not for ``servo-cli --help``.
COMMANDS = {
    "simulate": LazyCommand("servo_cli.cli.simulate:simulate",
                            "Simulate the closed loop, with all four estimators side by side, and log it."),
    "info": LazyCommand("servo_cli.cli.info:info",
                        "Duration, rate, topics with message counts, and the run's parameters."),
    "plot": LazyCommand("servo_cli.cli.plot:plot",
                        "Draw a figure of any log: a simulation (the paper's figure 1), a replay's estimates, "
                        "a recording."),
    "replay": LazyCommand("servo_cli.cli.replay:replay_command",
                          "Replay recorded logs' position and voltage through the estimators."),
    "import": LazyCommand("servo_cli.cli.import_:import_command",
                          "Convert a recorded run (.mat, CSV or JSON: time, position, voltage) into an MCAP log "
                          "for replay."),
    "sweep": LazyCommand("servo_cli.cli.sweep:sweep_command",
                         "Run a scenario, or replay a log, over a grid of parameters and score the estimators."),
    "bode": LazyCommand("servo_cli.cli.bode:bode_command",
                        "Frequency response F_hat/F of each estimator: analytic and measured."),
    "identify": LazyCommand("servo_cli.cli.identify:identify_command",
                            "Identify the axis model from a log: b, a, friction (and ripple), with uncertainty."),
    "export-firmware": LazyCommand("servo_cli.cli.export_firmware:export_firmware_command",
                                   "Write a model file's parameters as a C++17 header for a firmware."),
    "twin": LazyCommand("servo_cli.cli.twin:twin_command",
                        "Simulate an identified model against a recording: position fit, RMSE, force error."),
}


@click.group(cls=LazyGroup, lazy_commands=COMMANDS, context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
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
