"""Strict JSON for every ``--json`` output and JSON file: no ``NaN``/``Infinity`` (which
``json.dumps`` prints by default and no JSON parser need accept), no secrets.

:func:`dumps` replaces each non-finite float by ``null`` and, in each top-level object (or
each object of a top-level list), adds ``"non_finite": {"fields": [...], "reason": ...}``
naming the fields that were NaN or infinite (``metrics.uio.max``), so a null says why; every
string has its URLs redacted (:func:`servo_cli.common.redact.redact_text`). Then
``json.dumps(..., allow_nan=False)``.
"""
from __future__ import annotations

import json
import math
from typing import Any

from servo_cli.common.redact import redact_text

__all__ = ["NON_FINITE", "clean", "dumps"]

#: The key that names the fields printed as null because they were NaN or infinite.
NON_FINITE = "non_finite"
REASON = "not a finite number (NaN or infinite: no estimate, an empty window or a diverged estimator): printed as null"


def _clean(obj: Any, path: str, found: list[str]) -> Any:
    if isinstance(obj, float):
        if math.isfinite(obj):
            return obj
        found.append(f"{path}={'nan' if math.isnan(obj) else ('inf' if obj > 0 else '-inf')}")
        return None
    if isinstance(obj, str):
        return redact_text(obj)
    if isinstance(obj, dict):
        return {k: _clean(v, f"{path}.{k}" if path else str(k), found) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v, f"{path}[{i}]", found) for i, v in enumerate(obj)]
    if hasattr(obj, "item") and callable(obj.item) and getattr(obj, "shape", None) == ():  # numpy scalars
        return _clean(obj.item(), path, found)
    return obj


def clean(obj: Any) -> Any:
    """``obj`` with non-finite floats as None (and the ``non_finite`` note), URLs redacted."""
    if isinstance(obj, list):
        return [clean(v) for v in obj]
    found: list[str] = []
    out = _clean(obj, "", found)
    if found and isinstance(out, dict):
        out[NON_FINITE] = {"fields": found, "reason": REASON}
    return out


def dumps(obj: Any, **kwargs: Any) -> str:
    """Strict JSON text of ``obj`` (:func:`clean`, then ``allow_nan=False``)."""
    return json.dumps(clean(obj), allow_nan=False, **kwargs)
