"""The per-log summary of a fleet replay as one table (``--summary fleet.parquet``).

One row per log, flat columns (a column a log lacks is null):

- ``source``, ``output``, ``error`` (null unless the log failed; then most columns are null);
- ``samples``, ``rate_hz``, ``dt``, ``duration``, ``start_time_ns`` (log time of the first
  replayed sample; for drift over time);
- ``gaps`` (count), ``missing_samples`` (in the gaps), ``irregular_intervals``,
  ``dropped_unpaired``, ``bad_spans`` and ``bad_samples`` (rejected samples);
- ``axis_units`` (``linear`` or ``rotary``) and ``units_force`` (``N`` or ``N m``: the unit of
  the estimates' columns);
- ``estimators`` (comma-separated), ``uio_form``, ``position``, ``voltage``, ``truth``;
- ``param_<name>`` for each parameter used (``a``, ``b``, ``k``, ..., ``position_scale``);
- ``<estimator>_mean``, ``_rms``, ``_min``, ``_max``: the estimate of F over t >= t_min;
- ``<estimator>_error_rms``, ``_error_max``: of F - F_hat, when the log has the true F;
- ``compensated_model`` (``--compensate-model``: the estimate columns are the residual
  F - F_model) and ``model_file``;
- ``non_finite``: null, or why some estimator's columns are NaN (its estimates were not finite);
- ``window_start``, ``window_end``, ``window_first``, ``window_last``: with ``--start``/``--end``,
  the window as given and the first and last sample replayed [s from the log's start].

Written by the client from the rows the workers returned (:func:`write_summary`), as Parquet
or CSV, locally or to a URL (:func:`servo_cli.common.table.write_table`).
"""
from __future__ import annotations

from typing import Any, Mapping, Sequence

from servo_cli.common.table import write_table

_SCALARS = ("samples", "rate_hz", "dt", "duration", "start_time_ns", "irregular_intervals", "dropped_unpaired")


def summary_row(result: Mapping[str, Any]) -> dict[str, Any]:
    """A replay summary (``ReplayResult.as_dict()`` as the fleet task returns it) as a flat row."""
    row: dict[str, Any] = {"source": result["source"], "output": result.get("output"), "error": result.get("error")}
    if row["error"] is not None:
        return row
    for key in _SCALARS:
        row[key] = result.get(key)
    gaps = result.get("gaps") or []
    rejected = result.get("rejected") or []
    row["gaps"] = len(gaps)
    row["missing_samples"] = sum(int(g["missing"]) for g in gaps)
    row["bad_spans"] = len(rejected)
    row["bad_samples"] = sum(int(r["samples"]) for r in rejected)
    row["estimators"] = ",".join(result.get("estimators", ()))
    units = result.get("units") or {}
    row["axis_units"] = units.get("axis", "linear")  # the estimates' columns are in units_force
    row["units_force"] = units.get("force", "N")
    for key in ("uio_form", "position", "voltage", "truth"):
        row[key] = result.get(key)
    for name, value in (result.get("parameters") or {}).items():
        row[f"param_{name}"] = value
    row["k_source"] = (result.get("k_choice") or {}).get("source")  # option, metadata or log (chosen)
    for name, stats in (result.get("estimate_stats") or {}).items():
        for stat in ("mean", "rms", "min", "max"):
            row[f"{name}_{stat}"] = stats[stat]
    for name, metric in (result.get("metrics") or {}).items():
        row[f"{name}_error_rms"] = metric["rms"]
        row[f"{name}_error_max"] = metric["max"]
    # --compensate-model: the estimate columns are the residual F - F_model of model_file
    row["compensated_model"] = bool(result.get("compensated_model", False))
    row["model_file"] = result.get("model_file")
    bad = result.get("non_finite_estimates")
    row["non_finite"] = None if not bad else bad["reason"]  # why an estimator's columns are NaN
    for key in ("start", "end", "first", "last"):
        if result.get("window") is not None:
            row[f"window_{key}"] = result["window"][key]
    return row


def write_summary(results: Sequence[Mapping[str, Any]], path: str) -> None:
    """The fleet table of replay summaries to ``path`` (``.parquet`` or ``.csv``, path or URL)."""
    write_table([summary_row(r) for r in results], path, metadata={"servo_uio": "replay summary"})
