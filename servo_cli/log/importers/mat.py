"""MATLAB ``.mat`` files (v4 to v7, read by scipy) into the log (:mod:`.common`)."""
from __future__ import annotations

import os
from collections.abc import Mapping

import numpy as np

from servo_cli.common.errors import ServoCliError
from servo_cli.log.csv_columns import listed
from servo_cli.log.importers.common import EMPS_LOOP, ImportResult, _local_source, _parameter, import_arrays
from servo_cli.log.window import TimeWindow

# ------------------------------------------------------------------------------- .mat

def _loadmat_module():
    try:
        import scipy.io
    except ImportError:
        raise ServoCliError(
            "reading .mat files needs scipy (pip install scipy), or export the data to CSV"
        ) from None
    return scipy.io


def _read_mat(path: str) -> dict[str, np.ndarray]:
    sio = _loadmat_module()
    with open(path, "rb") as fh:
        head = fh.read(128)
    if head.startswith(b"\x89HDF") or b"MATLAB 7.3" in head[:116]:
        raise ServoCliError(
            f"{path}: a MATLAB v7.3 (HDF5) .mat file, which scipy cannot read; re-save it in MATLAB "
            "with save(..., '-v7') or export the signals to CSV"
        )
    try:
        return sio.loadmat(path, squeeze_me=False, mat_dtype=False)
    except NotImplementedError:  # scipy's own v7.3 detection
        raise ServoCliError(
            f"{path}: a MATLAB v7.3 (HDF5) .mat file, which scipy cannot read; re-save it in MATLAB "
            "with save(..., '-v7') or export the signals to CSV"
        ) from None
    except Exception as exc:  # scipy raises MatReadError, ValueError, TypeError... on bad files
        raise ServoCliError(f"{path}: not a readable MATLAB .mat file ({exc})") from None


def _mat_variable(data: Mapping[str, np.ndarray], path: str, name: str, what: str) -> np.ndarray:
    if name not in data:
        have = sorted(k for k in data if not k.startswith("__"))
        raise ServoCliError(
            f"{path}: no {what} variable {name!r} (variables: {listed(have, quote=False)})"
        )
    value = data[name]
    if value.dtype.kind in "OVSU":
        raise ServoCliError(f"{path}: variable {name!r} ({what}) is not a numeric array")
    return value



@_local_source
def import_mat(
    path: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    time_var: str = "t",
    position_var: str = "qm",
    voltage_var: str = "vir",
    gain_var: str | None = "gtau",
    voltage_gain: float | None = None,
    counts_var: str | None = None,
    position_scale: float = 1.0,
    encoder_resolution: float | None = None,
    attribution: str | None = None,
    a: float | None = None,
    b: float | None = None,
    k: float | None = None,
    p: float | None = None,
    L: float | None = None,
    sigma: float | None = None,
    smo_k: float | None = None,
    library: str | None = None,
    window: TimeWindow | None = None,
    units: str | None = None,
    reference_var: str | None = None,
    injection_var: str | None = None,
    loop_kp_var: str | None = None,
    loop_kv_var: str | None = None,
    loop: Mapping[str, float] | None = None,
) -> ImportResult:
    """Imports a MATLAB (v4 to v7, not v7.3) ``.mat`` file into a log (needs scipy).

    The defaults are the EMPS benchmark's names: time ``t`` [s], position ``qm`` [m], voltage
    ``vir`` [V] and the scalar drive gain ``gtau`` [N/V]. The voltage gain is ``voltage_gain``
    when given, else the scalar variable ``gain_var`` (an error if absent), else (with
    ``gain_var=None``) 1. ``reference_var`` (EMPS: ``qg``) is the loop's position reference
    (``/reference``; skipped when the file lacks it and ``loop_kp_var`` is given, i.e. the preset
    on a file without one); ``loop_kp_var``/``loop_kv_var`` (EMPS: ``kp``, ``kv``) are scalar
    variables holding the loop gains (default: :data:`EMPS_LOOP`, when the file lacks them);
    ``loop`` gives them explicitly. ``injection_var`` (EMPS: ``pulses_N``, the voltage pulses the
    PULSES recording adds to the loop's output; skipped when the file lacks it and the preset is
    in use) is the loop injection (``/loop_injection``). See :func:`import_arrays` for the rest.
    """
    src = os.fspath(path)
    data = _read_mat(src)
    t = _mat_variable(data, src, time_var, "time")
    x = _mat_variable(data, src, position_var, "position")
    u = _mat_variable(data, src, voltage_var, "voltage")
    signals = {"time": time_var, "position": position_var, "voltage": voltage_var}
    counts = None
    if counts_var is not None:
        counts = _mat_variable(data, src, counts_var, "counts")
        signals["counts"] = counts_var
    if voltage_gain is not None:
        gain = _parameter("voltage_gain", voltage_gain)
    elif gain_var is not None:
        if gain_var not in data:
            have = sorted(k for k in data if not k.startswith("__"))
            raise ServoCliError(
                f"{src}: no voltage gain variable {gain_var!r} (variables: {listed(have, quote=False)}); "
                "give the gain explicitly (--voltage-gain), or another variable (--gain-var)"
            )
        g = _mat_variable(data, src, gain_var, "voltage gain")
        if g.size != 1 or g.dtype.kind not in "biuf":
            raise ServoCliError(f"{src}: voltage gain variable {gain_var!r} is not a real scalar (shape {g.shape})")
        gain = _parameter(f"voltage gain variable {gain_var!r}", g.reshape(-1)[0])
        signals["voltage_gain"] = gain_var
    else:
        gain = 1.0
    reference = None
    preset = loop_kp_var is not None or loop_kv_var is not None
    if reference_var is not None and (reference_var in data or not preset):
        reference = _mat_variable(data, src, reference_var, "reference")
        signals["reference"] = reference_var
        if loop is None and preset:
            loop = {key: _mat_scalar(data, src, var, EMPS_LOOP[key]) if var is not None else EMPS_LOOP[key]
                    for key, var in (("kp", loop_kp_var), ("kv", loop_kv_var))}
    injection = None
    if injection_var is not None and (injection_var in data or not preset) and loop is not None:
        injection = _mat_variable(data, src, injection_var, "loop injection")
        signals["injection"] = injection_var
    elif injection_var is not None and not preset:
        raise ServoCliError(f"{src}: a loop injection ({injection_var!r}) needs the loop: --reference and "
                            "--loop-kp/--loop-kv")
    return import_arrays(
        t, x, u, output, source_file=src, signals=signals, position_scale=position_scale, voltage_gain=gain,
        counts=counts, encoder_resolution=encoder_resolution, attribution=attribution, library=library,
        a=a, b=b, k=k, p=p, L=L, sigma=sigma, smo_k=smo_k, window=window, units=units,
        reference=reference, loop=loop, injection=injection,
    )


def _mat_scalar(data: Mapping[str, np.ndarray], path: str, name: str, default: float) -> float:
    """The real scalar variable ``name`` of a .mat file, or ``default`` when the file lacks it."""
    if name not in data:
        return float(default)
    v = _mat_variable(data, path, name, "loop gain")
    if v.size != 1 or v.dtype.kind not in "biuf":
        raise ServoCliError(f"{path}: loop gain variable {name!r} is not a real scalar (shape {v.shape})")
    return _parameter(f"loop gain variable {name!r}", v.reshape(-1)[0])


