"""The digital twin stage (after identify): a model file's axis simulated against a recording,
open loop from the recorded input or closed loop through the drive's recorded loop
(:mod:`servo_cli.twin.twin`, ``servo-cli twin``)."""
from servo_cli.twin.twin import LOOPS, TwinResult, fit_percent, relative_error, rmse, run_twin, twin_log

__all__ = ["LOOPS", "TwinResult", "fit_percent", "relative_error", "rmse", "run_twin", "twin_log"]
