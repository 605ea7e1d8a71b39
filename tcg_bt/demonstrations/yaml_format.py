"""YAML demonstrations: several per file, transitions declared in the file::

    format: tcg-bt-demos/1
    transitions: [CORRECT, INCORRECT]
    demonstrations:
      - name: session_001
        actions:
          - [COMMAND, 0.0, 2.1]
          - {label: INCORRECT, start: 3.0, end: 3.6}
"""
from __future__ import annotations

import gc
import re
import sys
from pathlib import Path
from typing import Any, Iterable, NamedTuple, Sequence

import yaml

from ..errors import InputError
from ..limits import MAX_SECONDS, token
from ..yaml_written import Tagged, Written, load_written, written_value
from .demonstration import Action, Demonstration, check_time, checked_demonstration

DEMOS_FORMAT = "tcg-bt-demos/1"


_KINDS = {True: "mapping", False: "list"}
_TIME = re.compile(r"-?[0-9]+\.[0-9]+\Z")    # a time float() reads as YAML does (`_Actions`)


def _kind(value: Any) -> str | None:
    """'list' or 'mapping' for a collection (an action already read is a list), else None."""
    if isinstance(value, Written):
        return _KINDS[value.mapping]
    return "list" if isinstance(value, _Read) else None


def _line(value: Any, line: int) -> int:
    """The line where a value begins: a collection's own, else the line given (its key's)."""
    return value.line if isinstance(value, Written) else line


def _text(value: Any, path: str, line: int | None, fld: str) -> str:
    """A scalar's text as written (labels, names, keys): anything else is an error."""
    kind = _kind(value)
    if kind is not None:
        raise InputError(f"expected a label or name, got a {kind}", path,
                         value.line if isinstance(value, Written) else line, fld)
    return str(value)


_MERGE = "tag:yaml.org,2002:merge"


def _is_merge(key: Any) -> bool:
    """A merge key: a plain `<<`, or one tagged `!!merge`."""
    return (key.__class__ is str and key == "<<") or \
        (isinstance(key, Tagged) and key.tag == _MERGE)


def _mapping(w: Written, path: str, fld: str) -> dict[str, tuple[Any, int]]:
    """A mapping's values by key text, with their lines; keys must be scalars and unique. A
    merge key (`<<: *base`, `<<: [*a, *b]`) adds the entries of its mappings that the mapping
    does not have, as the safe loader merges them (the first of a list wins)."""
    out: dict[str, tuple[Any, int]] = {}
    merges = []
    for (k, v), line, at in zip(w.items, w.lines, w.value_lines):
        if _is_merge(k):
            merges.append((v, at))
            continue
        key = _text(k, path, line, f"{fld}{'.' if fld else ''}<key>")
        if key in out:
            raise InputError(f"duplicate key {token(key)}", path, line, fld or key)
        out[key] = (v, at)
    for v, at in merges:
        for src in (v.items if isinstance(v, Written) and not v.mapping else [v]):
            if not (isinstance(src, Written) and src.mapping):
                raise InputError("expected a mapping or list of mappings for merging", path,
                                 _line(src, at), fld or "<<")
            for key, value in _mapping(src, path, fld).items():
                out.setdefault(key, value)
    return out


class _Read(NamedTuple):
    """An action as read, its times checked (or the error that reading it gave, raised
    when its demonstration is reached, so that errors come in the order of the checks)."""

    label: str
    start: float
    end: float
    line: int
    error: InputError | None = None


def _action(value: Any, path: str, line: int, fld: str) -> _Read:
    """An action ([LABEL, START, END] or {label, start, end}) as read, or its error."""
    try:
        if isinstance(value, _Read):                    # an alias of an action read before
            return value
        if isinstance(value, Written) and not value.mapping and len(value.items) == 3:
            parts = list(zip(value.items, value.lines))
        elif isinstance(value, Written) and value.mapping:
            a = _mapping(value, path, fld)
            missing = [k for k in ("label", "start", "end") if k not in a]
            if missing:
                raise InputError(f"missing {', '.join(missing)}", path, line, fld)
            parts = [a["label"], a["start"], a["end"]]
        else:
            raise InputError("an action is [LABEL, START, END] or {label, start, end}",
                             path, line, fld)
        label = _text(parts[0][0], path, parts[0][1], f"{fld}.label")
        start, end = (_time(v, at, path, line, f"{fld}.{what}")
                      for what, (v, at) in zip(("start", "end"), parts[1:]))
        if end < start:
            raise InputError(f"{token(label)} ends at {end} before it starts at {start}",
                             path, line, f"{fld}.end")
        return _Read(sys.intern(label), start, end, line)
    except InputError as exc:
        return _Read("", 0.0, 0.0, line, exc)


def _time(value: Any, at: int, path: str, line: int, fld: str) -> float:
    """A time: a number (or text that is one) within `MAX_SECONDS`."""
    try:
        v = written_value(value) if isinstance(value, str) else value
    except yaml.YAMLError as exc:
        raise InputError(f"cannot read time: {getattr(exc, 'problem', exc)}", path, at, fld) from None
    except Exception:       # a tag's constructor refusing its text (`!!int 2.0`, `!!float ''`)
        raise InputError(f"cannot read time {token(str(value))}", path, at, fld) from None
    kind = _kind(v)
    if kind is not None:
        raise InputError(f"cannot read time: expected a number, got a {kind}", path, at, fld)
    try:
        if isinstance(v, bool):
            raise TypeError
        t = float(v)
    except (TypeError, ValueError, OverflowError):
        shown = token(v) if isinstance(v, (str, int, float)) else type(v).__name__
        raise InputError(f"cannot read time {shown}", path, line, fld) from None
    return check_time(t, path, line, fld)


class _Actions:
    """`load_written`'s `make` for a demonstration file: each action read as soon as its
    collection ends (a big file's actions are never all held as YAML data)."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __call__(self, where: tuple, w: Written) -> Any:
        if len(where) == 4 and where[0] == "demonstrations" and where[2] == "actions" \
                and where[1].__class__ is int and where[3].__class__ is int:
            items = w.items
            if len(items) == 3 and not w.mapping:       # the common case, [LABEL, 1.5, 2.0]
                label, s, e = items
                if label.__class__ is str and s.__class__ is str and e.__class__ is str \
                        and _TIME.match(s) and _TIME.match(e):
                    start, end = float(s), float(e)
                    if -MAX_SECONDS <= start <= end <= MAX_SECONDS:
                        return _Read(sys.intern(label), start, end, w.line)
            return _action(w, self.path, w.line, f"demonstrations[{where[1]}].actions[{where[3]}]")
        return w


def parse_yaml(text: str, path: str, transitions: Iterable[str] = ()) -> tuple[list[Demonstration], set[str]]:
    """Parse a YAML demonstration file; returns the demonstrations and the transition labels.

    Through `tcg_bt.files.load_written` (C parser, alias budget, built as the events arrive);
    keys, names and labels must be scalars, times numbers within `MAX_SECONDS`.
    """
    enabled = gc.isenabled()
    gc.disable()            # as the list reader does (`stream`): a big file is millions of young objects
    try:
        return _parse_yaml(text, path, transitions)
    finally:
        if enabled:
            gc.enable()


def _parse_yaml(text: str, path: str, transitions: Iterable[str]) -> tuple[list[Demonstration], set[str]]:
    root, root_line = load_written(text, path, _Actions(path))
    if root is None:
        raise InputError("empty demonstration file", path)
    if not isinstance(root, Written) or not root.mapping:
        raise InputError("expected a mapping with 'demonstrations'", path, root_line)
    top = _mapping(root, path, "")
    if "format" in top:
        fmt, line = top["format"]
        if _text(fmt, path, line, "format") != DEMOS_FORMAT:
            raise InputError(f"unknown format {token(str(fmt))}, expected {DEMOS_FORMAT!r}", path,
                             line, "format")
    trans = set(transitions)
    if "transitions" in top:
        node, line = top["transitions"]
        if not isinstance(node, Written) or node.mapping:
            raise InputError("must be a list of labels", path, _line(node, line), "transitions")
        trans |= {_text(n, path, at, f"transitions[{i}]")
                  for i, (n, at) in enumerate(zip(node.items, node.lines))}
    if "demonstrations" not in top:
        raise InputError("missing 'demonstrations'", path, root.line, "demonstrations")
    listed, line = top["demonstrations"]
    if not isinstance(listed, Written) or listed.mapping or not listed.items:
        raise InputError("must be a non-empty list", path, _line(listed, line), "demonstrations")
    names: set[str] = set()
    return [_demonstration(d, dline, i, path, trans, names)
            for i, (d, dline) in enumerate(zip(listed.items, listed.lines))], trans


def _demonstration(value: Any, dline: int, i: int, path: str, trans: set[str],
                   names: set[str]) -> Demonstration:
    if not isinstance(value, Written) or not value.mapping:
        raise InputError("each demonstration must be a mapping with 'name' and 'actions'",
                         path, dline, f"demonstrations[{i}]")
    dline = value.line
    d = _mapping(value, path, f"demonstrations[{i}]")
    name = _text(d["name"][0], path, d["name"][1], "name") if "name" in d else f"{Path(path).stem}_{i}"
    if name in names:
        raise InputError(f"duplicate demonstration name {token(name)}", path, dline, "name")
    names.add(name)
    listed = d.get("actions", (None, 0))[0]
    if not isinstance(listed, Written) or listed.mapping:
        raise InputError("missing list 'actions'", path, dline, f"demonstrations[{i}].actions")
    counts: dict[str, int] = {}
    actions = []
    for j, (item, line) in enumerate(zip(listed.items, listed.lines)):
        read = _action(item, path, line, f"demonstrations[{i}].actions[{j}]")
        if read.error is not None:
            raise read.error
        k = counts.get(read.label, 0)
        counts[read.label] = k + 1
        actions.append(Action(read.label, read.start, read.end, read.label in trans, k))
    return checked_demonstration(name, actions, trans, path, dline)


def format_yaml(demos: Sequence[Demonstration], transitions: Iterable[str]) -> str:
    """Write demonstrations as YAML (inverse of `parse_yaml`)."""
    lines = [f"format: {DEMOS_FORMAT}",
             f"transitions: [{', '.join(sorted(set(transitions)))}]",
             "demonstrations:"]
    for d in demos:
        lines.append(f"  - name: {d.name}")
        lines.append("    actions:")
        for a in d.actions:
            lines.append(f"      - [{a.label}, {a.start!r}, {a.end!r}]")
    return "\n".join(lines) + "\n"

