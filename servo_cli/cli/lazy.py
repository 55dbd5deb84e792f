"""A click group whose commands are imported on use: ``servo-cli --help`` and each command import
only what they need (a command's module imports its stage: numpy, the extension, matplotlib...).

The group holds a table ``name -> LazyCommand("module:attribute", short help)``; listing the
commands (``--help``) prints the short help from the table without importing any command, and
``get_command`` (running one, or its ``--help``) imports its module. tests/test_cli_startup.py
checks that each table entry's short help is the command's own (the first line of its help).
"""
from __future__ import annotations

import importlib
from collections.abc import Iterator, MutableMapping
from typing import NamedTuple

import click


class LazyCommand(NamedTuple):
    """Where a command lives (``"servo_cli.cli.info:info"``) and its one-line help for the list."""

    target: str
    short_help: str

    def load(self) -> click.Command:
        module, _, attribute = self.target.partition(":")
        return getattr(importlib.import_module(module), attribute)


class _Commands(MutableMapping):
    """``group.commands``: a mapping from names to commands that imports a lazy one on first
    access (``group.commands["replay"]``); membership and iteration import nothing."""

    def __init__(self, lazy: dict[str, LazyCommand]) -> None:
        self._lazy = dict(lazy)
        self._loaded: dict[str, click.Command] = {}

    def __getitem__(self, name: str) -> click.Command:
        if name not in self._loaded:
            if name not in self._lazy:
                raise KeyError(name)
            self._loaded[name] = self._lazy[name].load()
        return self._loaded[name]

    def __setitem__(self, name: str, command: click.Command) -> None:
        self._loaded[name] = command

    def __delitem__(self, name: str) -> None:
        known = name in self._loaded or name in self._lazy
        self._loaded.pop(name, None)
        self._lazy.pop(name, None)
        if not known:
            raise KeyError(name)

    def __iter__(self) -> Iterator[str]:
        return iter(dict.fromkeys([*self._lazy, *self._loaded]))

    def __len__(self) -> int:
        return len(set(self._lazy) | set(self._loaded))

    def __contains__(self, name: object) -> bool:
        return name in self._loaded or name in self._lazy

    def short_help(self, name: str) -> str | None:
        """The table's short help of a command not imported yet (None once it is: ask it)."""
        if name in self._loaded:
            return None
        return self._lazy[name].short_help


class LazyGroup(click.Group):
    """A ``click.Group`` with ``lazy_commands={name: LazyCommand(...)}``, imported on use."""

    def __init__(self, *args, lazy_commands: dict[str, LazyCommand] | None = None, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        eager = dict(self.commands)
        self.commands = _Commands(lazy_commands or {})
        self.commands.update(eager)

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(self.commands)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The commands and their short help, as click prints them, without importing any."""
        rows = []
        limit = formatter.width - 6 - max((len(n) for n in self.list_commands(ctx)), default=0)
        for name in self.list_commands(ctx):
            text = self.commands.short_help(name)
            if text is None:
                command = self.commands[name]
                if command.hidden:
                    continue
                text = command.get_short_help_str(limit)
            else:  # shortened as click shortens a command's help
                text = click.Command(name, help=text).get_short_help_str(limit)
            rows.append((name, text))
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)
