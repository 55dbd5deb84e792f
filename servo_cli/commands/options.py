"""Option parsing shared by the commands."""
from __future__ import annotations

from typing import Sequence

import click


def parse_estimators(value: str, allowed: Sequence[str]) -> tuple[str, ...]:
    """``--estimator``: one name, ``all``, or a comma-separated list of ``allowed`` names."""
    names = [v.strip() for v in value.split(",") if v.strip()]
    if names == ["all"]:
        return tuple(allowed)
    bad = [n for n in names if n not in allowed]
    if bad or not names:
        raise click.BadParameter(f"{', '.join(bad) or repr(value)}: choose {', '.join(allowed)}, all (or a comma list)",
                                 param_hint="'--estimator'")
    return tuple(dict.fromkeys(names))
