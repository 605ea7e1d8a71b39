"""Errors that tell a user exactly what is wrong with an input: file, line, field."""
from __future__ import annotations


class TCGError(Exception):
    """Base class of every error tcg-bt raises on purpose."""


class InputError(TCGError, ValueError):
    """Bad input: names the file, the line (or field) and what is wrong.

    The command line turns it into exit status 2 without writing anything.
    """

    def __init__(self, message: str, path: str | None = None, line: int | None = None,
                 field: str | None = None):
        self.path = path
        self.line = line
        self.field = field
        self.reason = message
        where = []
        if path is not None:
            where.append(str(path))
        if line is not None:
            where.append(f"line {line}")
        if field is not None:
            where.append(f"field {field!r}")
        super().__init__(f"{': '.join([', '.join(where)] if where else [])}{': ' if where else ''}{message}")


class ModelError(InputError):
    """A model file that cannot be loaded (wrong version, corrupt, inconsistent)."""
