"""Coverage instrumentation of this project's Python code for the atheris targets.

``atheris.instrument_imports`` handles modules loaded by the standard loader only (an
editable install uses a custom one) and ``atheris.instrument_all`` instruments every loaded
module (numpy, mcap, ...: about 15 s at start-up). This instruments the functions of the
loaded modules whose names start with the given prefixes, methods and properties included,
in about a second.
"""
from __future__ import annotations

import inspect
import sys
import types

import atheris


def _functions(module: types.ModuleType):
    seen: set[int] = set()
    stack = list(vars(module).values())
    while stack:
        obj = stack.pop()
        if id(obj) in seen:
            continue
        seen.add(id(obj))
        if isinstance(obj, (staticmethod, classmethod)):
            stack.append(obj.__func__)
        elif isinstance(obj, property):
            stack.extend(f for f in (obj.fget, obj.fset, obj.fdel) if f is not None)
        elif inspect.isfunction(obj) and obj.__module__ == module.__name__:
            yield obj
        elif inspect.isclass(obj) and obj.__module__ == module.__name__:
            stack.extend(vars(obj).values())


def instrument_modules(prefixes: tuple[str, ...]) -> int:
    """Instruments every function of the loaded modules named ``prefix`` or ``prefix.*``."""
    count = 0
    for name, module in list(sys.modules.items()):
        if module is None or not any(name == p or name.startswith(p + ".") for p in prefixes):
            continue
        for func in _functions(module):
            atheris.instrument_func(func)
            count += 1
    return count
