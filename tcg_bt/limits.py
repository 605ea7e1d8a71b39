"""What a file tcg-bt reads may ask for, and the check of every number read from one.

Why a module of its own: the limits bound the work and memory any input can ask for
(a file's size, YAML aliases, digits, times), and every reader (files, YAML, the model
schema, statistics, perception) states its refusals against the same figures, so that
the errors and the documented limits (docs/reliability.md) are one list.

Numbers (`number`, `integer`): finite, within bounds, not a bool. Messages quote an
offending token cut to `MAX_TOKEN` characters (`token`), never whole lines of a file.
"""
from __future__ import annotations

import math
from typing import Any

from .errors import InputError

MAX_FILE_BYTES = 512 * 2**20        # 512 MiB: far above any model, demonstration set or tree
MAX_ALIASES = 64                     # YAML alias references per document (tcg-bt writes none)
MAX_MERGED = 10_000                  # mapping entries that YAML merge keys (<<) may copy, in all
MAX_INT_DIGITS = 15                  # integers below 10**15, exact as floats too
MAX_SECONDS = 1e12                   # |time| of a demonstration (about 31,700 years)
MAX_TOKEN = 40                       # characters of an offending token quoted in a message


def token(value: Any) -> str:
    """`repr` of an offending token, cut to `MAX_TOKEN` characters: messages quote the
    token that is wrong, never whole lines of someone else's file."""
    text = value if isinstance(value, str) else str(value)
    if len(text) > MAX_TOKEN:
        return repr(text[:MAX_TOKEN]) + f"... ({len(text)} characters)"
    return repr(text)


def number(value: Any, fld: str, lo: float = -MAX_SECONDS, hi: float = MAX_SECONDS,
           path: str | None = None, line: int | None = None, error=InputError) -> float:
    """A finite float in [lo, hi] (ints are accepted, bools are not)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(f"expected float, got {type(value).__name__}", path, line, fld)
    try:
        v = float(value)
    except OverflowError:
        raise error(f"number out of range [{lo:g}, {hi:g}]", path, line, fld) from None
    if not math.isfinite(v):
        raise error(f"must be finite, got {v}", path, line, fld)
    if v < lo:
        raise error(f"must be at least {lo:g}, got {v!r}", path, line, fld)
    if v > hi:
        raise error(f"must be at most {hi:g}, got {v!r}", path, line, fld)
    return v


def integer(value: Any, fld: str, lo: int = 0, hi: int = 10**MAX_INT_DIGITS - 1,
            path: str | None = None, line: int | None = None, error=InputError) -> int:
    """An int (not a bool) in [lo, hi]."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise error(f"expected int, got {type(value).__name__}", path, line, fld)
    if not lo <= value <= hi:
        shown = value if abs(value) < 10**MAX_INT_DIGITS else f"an integer of more than {MAX_INT_DIGITS} digits"
        raise error(f"must be at least {lo}, got {shown}" if value < lo else
                    f"must be at most {hi}, got {shown}", path, line, fld)
    return value
