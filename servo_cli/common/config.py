"""Reading a TOML parameter file."""
from __future__ import annotations

import sys
from typing import Any

from servo_cli.common.errors import ServoCliError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


#: A table of a model file (servo-cli identify) that describes the fit: not parameters, skipped.
IGNORED_TABLES = ("identification",)


def toml_value(v: Any) -> str:
    """One value as TOML text (what the model file and the ``[[position_force]]`` tables write):
    booleans, integers, floats (``repr``, so they read back bit for bit; ``nan``/``inf``),
    arrays of these, strings quoted and escaped."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if v != v:
            return "nan"
        if v in (float("inf"), float("-inf")):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    s = str(v).replace("\\", "\\\\").replace('"', '\\"')
    s = "".join(c if c >= " " and c != "\x7f" else f"\\u{ord(c):04x}" for c in s)  # no raw control character
    return f'"{s}"'


def read_toml(path: str) -> dict[str, Any]:
    """The tables of a TOML file; a missing or malformed file is one error naming it."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ServoCliError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ServoCliError(f"{path}: is a directory, not a TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ServoCliError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:  # arrays or inline tables nested thousands deep (tomllib recurses)
        raise ServoCliError(f"{path}: not a usable TOML file: arrays or tables nested too deep") from None
    except (ValueError, OverflowError, MemoryError) as exc:  # e.g. an integer past Python's 4300 digits
        raise ServoCliError(f"{path}: not a usable TOML file: {' '.join(str(exc).split())[:200]}") from None


#: An array of tables a config passes through as it is (the position force: checked by its reader,
#: servo_cli.common.position_force.from_toml).
ARRAY_TABLES = ("position_force",)


def load_config(path: str) -> dict[str, Any]:
    """Flat parameter table from a TOML file (a ``[scenario]`` or ``[plant]`` table is flattened
    too; an ``[identification]`` table, written by ``servo-cli identify`` with what the
    simulation has no parameter for, is skipped; the ``[[position_force]]`` array of tables is
    kept as it is, a list under ``position_force``)."""
    data = read_toml(path)
    flat: dict[str, Any] = {}
    for key, value in data.items():
        if key in IGNORED_TABLES and isinstance(value, dict):
            continue
        if key in ARRAY_TABLES and isinstance(value, list):
            flat[key] = value
            continue
        if isinstance(value, dict):
            for k, v in value.items():
                if isinstance(v, dict):
                    raise ServoCliError(f"{path}: nested table [{key}.{k}] is not a parameter")
                flat[k] = _checked(path, k, v)
        else:
            flat[key] = _checked(path, key, value)
    return flat


def _checked(path: str, key: str, value: Any) -> Any:
    """A number as a float, finite and within the physical bounds of its parameter
    (:data:`servo_cli.common.parameters.BOUNDS`); other values as they are (the scenario checks
    their type)."""
    from servo_cli.common.parameters import check_values, number

    if isinstance(value, bool) or not isinstance(value, (int, float)):
        if isinstance(value, list):
            raise ServoCliError(f"{path}: {key} is an array, not a parameter value")
        return value
    f = number(value, path, key)
    check_values({key: f}, path)
    return value if isinstance(value, int) and abs(value) < 2 ** 53 else f
