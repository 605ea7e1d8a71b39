"""Demonstrations: timed actions read from the authors' text format or from YAML.

An action is the paper's quartet {l, s_t, e_t, tau}; a demonstration is a named
list of actions. Readers validate everything and raise `InputError` naming the
file, the line and what is wrong, so nothing half-read is ever learned from.

Text format (one file per demonstration, one end point per line)::

    COMMAND_0_s 0.0
    COMMAND_0_e 2.1
    INCORRECT_0_s 3.0
    INCORRECT_0_e 3.6

`LABEL_k_s` / `LABEL_k_e`, where k counts the occurrences of LABEL in the file.
Labels may contain underscores (`P_DQA_0_s`). Blank lines and `#` comments are
ignored. Which labels are transitions is said on the command line.

YAML format (several demonstrations per file)::

    format: tcg-bt-demos/1
    transitions: [CORRECT, INCORRECT]
    demonstrations:
      - name: session_001
        actions:
          - [COMMAND, 0.0, 2.1]
          - {label: INCORRECT, start: 3.0, end: 3.6}

Folders are walked for their files ending in `.txt` (text), `.yaml` or `.yml` (YAML):
others are skipped (`Listing.skipped`), hidden ones too; a file given directly is read
whatever its name (YAML by those two extensions, else text). A file met twice (the same
folder twice, a file and its folder, a link to a file already listed) is read once.
"""
from __future__ import annotations

import functools
import gc
import itertools
import math
import operator
import os
import stat
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, NamedTuple, Sequence

import yaml

from .errors import InputError
from .files import MAX_SECONDS, ScalarReader, compose_yaml, read_listed_text, read_text, token

DEMOS_FORMAT = "tcg-bt-demos/1"


class Action(NamedTuple):
    """One atomic action {l, s_t, e_t, tau}; `index` is its occurrence k in the demonstration.

    A named tuple: immutable, and cheap to make by the hundred thousand.
    """

    label: str
    start: float
    end: float
    transition: bool = False
    index: int = 0

    @property
    def duration(self) -> float:
        return self.end - self.start


@dataclass
class Demonstration:
    """A named, validated list of actions, kept sorted by start time (robot actions first on ties)."""

    name: str
    actions: list[Action]
    source: str = ""

    def __post_init__(self) -> None:
        self.actions = sort_actions(self.actions)

    @property
    def robot_actions(self) -> list[Action]:
        return [a for a in self.actions if not a.transition]

    @property
    def transitions(self) -> list[Action]:
        return [a for a in self.actions if a.transition]

    @property
    def start(self) -> float:
        return min(a.start for a in self.actions)

    @property
    def end(self) -> float:
        return max(a.end for a in self.actions)


def sort_actions(actions: Iterable[Action]) -> list[Action]:
    """Sort by start; at equal starts a robot action comes first, so a response that
    starts with a prompt never becomes the node that starts the sequence."""
    return sorted(actions, key=lambda a: (a.start, a.transition, a.end, a.label, a.index))


def reindex(actions: Iterable[Action]) -> list[Action]:
    """Sorted, with each action's `index` renumbered per label in time order (the k of LABEL_k)."""
    counts: dict[str, int] = {}
    out = []
    for a in sort_actions(actions):
        k = counts.get(a.label, 0)
        counts[a.label] = k + 1
        out.append(a._replace(index=k))
    return out


def _check_time(value: float, path: str, line: int | None, fld: str) -> float:
    if not math.isfinite(value):
        raise InputError(f"time is {value}, must be a finite number", path, line, fld)
    if not -MAX_SECONDS <= value <= MAX_SECONDS:
        # bounded so that whatever is learned (durations, waits) can be loaded back
        raise InputError(f"time {value!r} is out of range [-{MAX_SECONDS:g}, {MAX_SECONDS:g}] s",
                         path, line, fld)
    return value


START = "START"
RESERVED_ROBOT = ("END", START)     # the model's own markers (context.END, the history's START)
RESERVED_TRANSITION = ("TIMEOUT",)  # the trigger of a timeout (context.TIMEOUT)


def check_label(label: str, transition: bool, path: str | None = None, line: int | None = None,
                fld: str | None = "label") -> None:
    """Refuse a label the model would confuse with its own markers (or an empty one)."""
    if not label:
        raise InputError("empty label", path, line, fld)
    if not transition and label in RESERVED_ROBOT:
        raise InputError(f"robot action {label!r} has a reserved name (END and START are the model's "
                         "own markers): rename it", path, line, fld)
    if transition and label in RESERVED_TRANSITION:
        raise InputError(f"transition {label!r} has a reserved name (TIMEOUT is the trigger of a "
                         "timeout): rename it", path, line, fld)


def check_labels(demos: Sequence[Demonstration], transitions: Iterable[str] = ()) -> None:
    """`check_label` over demonstrations and transition labels; the error names the first file.

    Called by the readers (`read_demonstrations`, `tcg_bt.ros.bags.read_bags`); learning may
    call it too for demonstrations made in code.
    """
    seen: set[tuple[str, bool]] = set()
    for d in demos:
        for a in d.actions:
            key = (a.label, a.transition)
            if key not in seen:
                seen.add(key)
                check_label(a.label, a.transition, d.source or d.name)
    for t in sorted(set(transitions)):
        check_label(t, True, fld="transitions")


def _finish(name: str, actions: list[Action], transitions: set[str], path: str,
            line: int | None = None) -> Demonstration:
    if not actions:
        raise InputError("demonstration has no actions", path, line)
    if not any(not a.transition for a in actions):
        raise InputError("demonstration has no non-transition (robot) action; "
                         f"transitions are {sorted(transitions)}", path, line)
    return Demonstration(name=name, actions=actions, source=path)


def parse_text(text: str, path: str, transitions: Iterable[str] = (), name: str | None = None
               ) -> Demonstration:
    """Parse one demonstration in the authors' `LABEL_k_s TIME` format."""
    transitions = transitions if isinstance(transitions, (set, frozenset)) else set(transitions)
    fast = _parse_text_fast(text, path, transitions, name)
    if fast is not None:
        return fast[0]
    return _parse_text_careful(text, path, transitions, name)


def _parse_text_careful(text: str, path: str, transitions: set[str] | frozenset[str],
                        name: str | None) -> Demonstration:
    """`parse_text` line by line: every error names its line and field."""
    starts: dict[tuple[str, int], tuple[float, int]] = {}
    ends: dict[tuple[str, int], tuple[float, int]] = {}
    isfinite = math.isfinite
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0] if "#" in raw else raw
        parts = line.split()
        if not parts:
            continue
        if len(parts) != 2:
            # the count of fields, not the line: the file may be anything (a symlink to a secret)
            raise InputError(f"expected 'LABEL_k_s TIME' or 'LABEL_k_e TIME', got {len(parts)} "
                             f"field{'s' if len(parts) != 1 else ''}", path, lineno)
        key, value = parts
        pieces = key.rsplit("_", 2)
        if (len(pieces) != 3 or pieces[2] not in ("s", "e") or not pieces[0]
                or not (pieces[1].isascii() and pieces[1].isdigit()) or len(pieces[1]) > 9):
            raise InputError(f"cannot read end point {token(key)}: expected LABEL_k_s or LABEL_k_e",
                             path, lineno, "label")
        try:
            t = float(value)
        except ValueError:
            raise InputError(f"cannot read time {token(value)}", path, lineno, "time") from None
        if not isfinite(t) or not -MAX_SECONDS <= t <= MAX_SECONDS:
            _check_time(t, path, lineno, "time")
        ident = (pieces[0], int(pieces[1]))
        table = starts if pieces[2] == "s" else ends
        if ident in table:
            raise InputError(f"duplicate end point {key} (first on line {table[ident][1]})",
                             path, lineno, "label")
        table[ident] = (t, lineno)
    if not starts and not ends:
        raise InputError("empty demonstration file", path)
    actions = []
    for ident, (s, sline) in starts.items():
        if ident not in ends:
            raise InputError(f"start of {ident[0]}_{ident[1]} has no end", path, sline, "label")
        e, eline = ends[ident]
        if e < s:
            raise InputError(f"{ident[0]}_{ident[1]} ends at {e} before it starts at {s}",
                             path, eline, "time")
        actions.append(Action(sys.intern(ident[0]), s, e, ident[0] in transitions, ident[1]))
    for ident, (_, eline) in ends.items():
        if ident not in starts:
            raise InputError(f"end of {ident[0]}_{ident[1]} has no start", path, eline, "label")
    return _finish(name or _stem(path), actions, transitions, path)


def _stem(path: str) -> str:
    """os.path.splitext(os.path.basename(path))[0], without their frames (once per file)."""
    if os.altsep is not None or os.sep != "/":
        return os.path.splitext(os.path.basename(path))[0]
    base = path[path.rfind("/") + 1:]
    dot = base.rfind(".")
    if dot > 0 and base[:dot].lstrip("."):     # as splitext: leading dots never split
        return base[:dot]
    return base


def _stems(paths: list[str]) -> list[str]:
    """`list(map(_stem, paths))`, without a frame per file: base names cut at their last
    dot unless only dots come before it (as splitext)."""
    if os.altsep is not None or os.sep != "/":
        return list(map(_stem, paths))
    bases = [p.rpartition("/")[2] for p in paths]
    return [b if not h.lstrip(".") else h for b, h in zip(bases, [b.rpartition(".")[0] for b in bases])]


class _Plan:
    """What a well-formed text file's sequence of end-point keys says, whatever its times:
    the actions in the order of their start lines (label interned, occurrence index), and
    where each one's start and end times are among the file's times. Files of one protocol
    repeat a few sequences of keys, so a plan is made once and read off for each file.
    Compared by identity (a plan is made once per sequence)."""

    __slots__ = ("labels", "indices", "starts", "ends", "keys")

    def __init__(self, labels: tuple[str, ...], indices: tuple[int, ...],
                 starts: Callable[[list[float]], tuple[float, ...]],
                 ends: Callable[[list[float]], tuple[float, ...]], keys: str = ""):
        self.labels, self.indices = labels, indices
        self.starts, self.ends = starts, ends       # times -> start (end) times, in that order
        self.keys = keys                            # its sequence of keys, joined by spaces


PLANS = 4096        # distinct key sequences remembered (a protocol makes a few dozen)
_plans: dict[str, _Plan | None] = {}    # keys joined by spaces (cheaper to hash than a tuple)
_make_action = functools.partial(tuple.__new__, Action)     # Action._make without its Python frame


def _getter(positions: list[int]) -> Callable[[list[float]], tuple[float, ...]]:
    if len(positions) == 1:
        i = positions[0]
        return lambda times: (times[i],)
    return operator.itemgetter(*positions)


def _plan(keys: str) -> _Plan | None:
    """The plan of a sequence of keys (joined by spaces); None when any key is not
    LABEL_k_s / LABEL_k_e, one repeats, or a start has no end (the careful parser then names
    the line)."""
    starts: dict[tuple[str, int], int] = {}
    ends: dict[tuple[str, int], int] = {}
    for pos, key in enumerate(keys.split(" ")):
        pieces = key.rsplit("_", 2)
        if len(pieces) != 3:
            return None
        label, k, which = pieces
        if not label or not k.isascii() or not k.isdigit() or len(k) > 9:
            return None
        table = starts if which == "s" else ends if which == "e" else None
        ident = (sys.intern(label), int(k))
        if table is None or ident in table:
            return None
        table[ident] = pos
    if not starts or starts.keys() != ends.keys():
        return None
    return _Plan(tuple(label for label, _ in starts), tuple(k for _, k in starts),
                 _getter(list(starts.values())), _getter([ends[i] for i in starts]), keys)


def _plan_of(keys: str) -> _Plan | None:
    """`_plan(keys)`, remembered (at most PLANS sequences)."""
    plan = _plans.get(keys, _plans)
    if plan is _plans:
        plan = _plan(keys)
        if len(_plans) >= PLANS:
            _plans.clear()
        _plans[keys] = plan
    return plan


def _planned(text: str) -> tuple[_Plan, tuple[float, ...], tuple[float, ...]] | None:
    """A well-formed file's plan and its actions' start and end times (in the plan's order);
    None on anything unusual: a comment, an odd count of fields, a key, a time or an end
    before its start that the careful parser must report."""
    if "#" in text:
        return None
    tokens = text.split()
    if len(tokens) % 2 or not tokens:
        return None
    keys = " ".join(tokens[0::2])       # none has a space: split() cut at every whitespace
    plan = _plans.get(keys, _plans)
    if plan is _plans:
        plan = _plan_of(keys)
    if plan is None:
        return None
    try:
        times = list(map(float, tokens[1::2]))
    except ValueError:
        return None
    starts, ends = plan.starts(times), plan.ends(times)
    # every time is a start or an end: a NaN fails its `<=`; with none, and every start at
    # most its end, min(starts) and max(ends) are the least and the greatest of the times
    # (an infinity is out of the bounds)
    if not (all(map(operator.le, starts, ends)) and -MAX_SECONDS <= min(starts)
            and max(ends) <= MAX_SECONDS):
        return None
    return plan, starts, ends


_isfinite = math.isfinite
_new = object.__new__
_new_tuple = tuple.__new__


def _parse_text_fast(text: str, path: str, transitions: set[str] | frozenset[str], name: str | None
                     ) -> tuple[Demonstration, _Plan | None] | None:
    """The common case of a well-formed file, without line bookkeeping (`_planned`); None on
    anything unusual, so that the careful parser finds and reports the exact line. With the
    demonstration comes its plan when its actions are in the plan's order (distinct starts
    in the order of the lines), else None."""
    found = _planned(text)
    if found is None:
        return None
    plan, starts, ends = found
    flags = tuple(map(transitions.__contains__, plan.labels))
    if False not in flags:
        return None
    return _built(plan, starts, ends, flags, path, name or _stem(path))


def _built(plan: _Plan, starts: tuple[float, ...], ends: tuple[float, ...], flags: tuple[bool, ...],
           path: str, name: str) -> tuple[Demonstration, _Plan | None]:
    """The demonstration of a planned file, and its plan when its actions are in the plan's
    order (else None: sorted as Demonstration sorts)."""
    actions = list(map(_make_action, zip(plan.labels, starts, ends, flags, plan.indices)))
    if not all(map(operator.lt, starts, starts[1:])):
        # ties or lines out of time order: sorted as Demonstration sorts
        return Demonstration(name=name, actions=actions, source=path), None
    # already in the order Demonstration sorts into (distinct starts): built without sorting
    demo = _new(Demonstration)
    demo.__dict__.update(name=name, actions=actions, source=path)
    return demo, plan


class Planned(NamedTuple):
    """A well-formed text file as counting takes it, without its Demonstration: its plan,
    its actions' transition marks, start and end times (in the plan's order, which is the
    time order: distinct starts) and its path. `DemonstrationStream.planned` yields these."""

    plan: _Plan
    flags: tuple[bool, ...]
    starts: tuple[float, ...]
    ends: tuple[float, ...]
    source: str


def format_text(demo: Demonstration) -> str:
    """Write a demonstration in the authors' text format (inverse of `parse_text`)."""
    counts: dict[str, int] = {}
    points = []
    for a in demo.actions:
        k = counts.get(a.label, 0)
        counts[a.label] = k + 1
        points.append((a.start, 0, f"{a.label}_{k}_s {a.start!r}"))
        points.append((a.end, 1, f"{a.label}_{k}_e {a.end!r}"))
    points.sort(key=lambda p: (p[0], p[1]))
    return "".join(p[2] + "\n" for p in points)


def _yaml_line(node) -> int | None:
    mark = getattr(node, "start_mark", None)
    return mark.line + 1 if mark is not None else None


def _text(node, path: str, fld: str) -> str:
    """A scalar node's text as written (labels, names, keys): anything else is an error."""
    if not isinstance(node, yaml.ScalarNode):
        raise InputError(f"expected a label or name, got a {'list' if isinstance(node, yaml.SequenceNode) else 'mapping'}",
                         path, _yaml_line(node), fld)
    return node.value


def _mapping(node, path: str, fld: str) -> dict:
    """A mapping node's entries by key text; keys must be scalars and unique."""
    out: dict[str, object] = {}
    for k, v in node.value:
        key = _text(k, path, f"{fld}{'.' if fld else ''}<key>")
        if key in out:
            raise InputError(f"duplicate key {token(key)}", path, _yaml_line(k), fld or key)
        out[key] = v
    return out


def parse_yaml(text: str, path: str, transitions: Iterable[str] = ()) -> tuple[list[Demonstration], set[str]]:
    """Parse a YAML demonstration file; returns the demonstrations and the transition labels.

    Through `tcg_bt.files.compose_yaml` (C parser, alias budget); keys, names and labels must
    be scalars, times numbers within `MAX_SECONDS`.
    """
    enabled = gc.isenabled()
    gc.disable()            # as in _parse_many: a big file's node graph is millions of young objects
    try:
        return _parse_yaml(text, path, transitions)
    finally:
        if enabled:
            gc.enable()


def _parse_yaml(text: str, path: str, transitions: Iterable[str]) -> tuple[list[Demonstration], set[str]]:
    root = compose_yaml(text, path)
    if root is None:
        raise InputError("empty demonstration file", path)
    if not isinstance(root, yaml.MappingNode):
        raise InputError("expected a mapping with 'demonstrations'", path, _yaml_line(root))
    scalar = ScalarReader()
    top = _mapping(root, path, "")
    fmt = top.get("format")
    if fmt is not None and _text(fmt, path, "format") != DEMOS_FORMAT:
        raise InputError(f"unknown format {token(fmt.value)}, expected {DEMOS_FORMAT!r}", path,
                         _yaml_line(fmt), "format")
    trans = set(transitions)
    if "transitions" in top:
        node = top["transitions"]
        if not isinstance(node, yaml.SequenceNode):
            raise InputError("must be a list of labels", path, _yaml_line(node), "transitions")
        trans |= {_text(n, path, f"transitions[{i}]") for i, n in enumerate(node.value)}
    if "demonstrations" not in top:
        raise InputError("missing 'demonstrations'", path, _yaml_line(root), "demonstrations")
    demos_node = top["demonstrations"]
    if not isinstance(demos_node, yaml.SequenceNode) or not demos_node.value:
        raise InputError("must be a non-empty list", path, _yaml_line(demos_node), "demonstrations")
    demos = []
    names: set[str] = set()
    for i, dnode in enumerate(demos_node.value):
        dline = _yaml_line(dnode)
        if not isinstance(dnode, yaml.MappingNode):
            raise InputError("each demonstration must be a mapping with 'name' and 'actions'",
                             path, dline, f"demonstrations[{i}]")
        d = _mapping(dnode, path, f"demonstrations[{i}]")
        name = _text(d["name"], path, "name") if "name" in d else f"{Path(path).stem}_{i}"
        if name in names:
            raise InputError(f"duplicate demonstration name {token(name)}", path, dline, "name")
        names.add(name)
        if "actions" not in d or not isinstance(d["actions"], yaml.SequenceNode):
            raise InputError("missing list 'actions'", path, dline, f"demonstrations[{i}].actions")
        counts: dict[str, int] = {}
        actions = []
        for j, anode in enumerate(d["actions"].value):
            aline = _yaml_line(anode)
            fld = f"demonstrations[{i}].actions[{j}]"
            if isinstance(anode, yaml.SequenceNode) and len(anode.value) == 3:
                lnode, s, e = anode.value
            elif isinstance(anode, yaml.MappingNode):
                a = _mapping(anode, path, fld)
                missing = [k for k in ("label", "start", "end") if k not in a]
                if missing:
                    raise InputError(f"missing {', '.join(missing)}", path, aline, fld)
                lnode, s, e = a["label"], a["start"], a["end"]
            else:
                raise InputError("an action is [LABEL, START, END] or {label, start, end}",
                                 path, aline, fld)
            label = _text(lnode, path, f"{fld}.label")
            times = []
            for what, node in (("start", s), ("end", e)):
                try:
                    v = scalar(node)
                except yaml.YAMLError as exc:
                    raise InputError(f"cannot read time: {getattr(exc, 'problem', exc)}", path,
                                     _yaml_line(node), f"{fld}.{what}") from None
                try:
                    if isinstance(v, (bool, yaml.Node)):
                        raise TypeError
                    t = float(v)
                except (TypeError, ValueError, OverflowError):
                    shown = token(v) if isinstance(v, (str, int, float)) else type(v).__name__
                    raise InputError(f"cannot read time {shown}", path, aline, f"{fld}.{what}") from None
                times.append(_check_time(t, path, aline, f"{fld}.{what}"))
            if times[1] < times[0]:
                raise InputError(f"{token(label)} ends at {times[1]} before it starts at {times[0]}",
                                 path, aline, f"{fld}.end")
            k = counts.get(label, 0)
            counts[label] = k + 1
            actions.append(Action(sys.intern(label), times[0], times[1], label in trans, k))
        demos.append(_finish(name, actions, trans, path, dline))
    return demos, trans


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


DEMO_SUFFIXES = (".txt", ".yaml", ".yml")    # what a folder's walk reads (YAML: the last two)


class Listing:
    """What listing the given paths found besides the files to read: `skipped`, the files of
    folders whose names do not end in one of `DEMO_SUFFIXES` (never read), and `duplicates`,
    (path, first) for a file met again (the same folder twice, a file given directly and
    through its folder, a symbolic or hard link to a file already listed): read once, as
    `first`."""

    __slots__ = ("skipped", "duplicates")

    def __init__(self) -> None:
        self.skipped: list[str] = []
        self.duplicates: list[tuple[str, str]] = []

    def messages(self) -> list[str]:
        """One warning per file met again."""
        return [f"{path}: given twice: read once" if path == first else
                f"{path}: the same file as {first}: read once" for path, first in self.duplicates]


class ListingWarning(UserWarning):
    """A file given twice (warned when no `Listing` is passed to collect it)."""


def _walk(top: str, dev: int, skipped: list[str]) -> tuple[dict[str, bool], dict[str, Any]]:
    """Every file under `top` whose name ends in one of `DEMO_SUFFIXES`, except hidden ones,
    each with whether its directory entry says a regular file (not a link:
    `read_listed_text` then spares a stat); and each one's identity (device, inode) where
    known, for `_listing` to read a file met twice once. The identity of a regular file is
    its folder's device (one stat per folder) and its entry's inode (from the listing: no
    stat per file); a link's is its target's (a stat, links are few). Other files go to
    `skipped`. An unreadable folder, a symbolic link to a folder (not followed: it could
    loop) or a special file is an error, never skipped (special files when read)."""
    def fail(exc: OSError) -> None:
        raise InputError(f"cannot read folder: {exc.strerror or exc}", exc.filename or top)

    out: dict[str, bool] = {}
    keys: dict[str, Any] = {}
    suffixes = DEMO_SUFFIXES
    pending = [(top, dev)]
    while pending:
        root, dev = pending.pop()
        try:
            with os.scandir(root) as it:
                entries = list(it)
        except OSError as exc:
            fail(exc)
        for entry in entries:
            name = entry.name
            if name.startswith("."):
                continue
            try:
                folder = entry.is_dir()
            except OSError:
                folder = False
            if not folder:
                if not name.endswith(suffixes):
                    skipped.append(entry.path)
                    continue
                try:
                    regular = entry.is_file(follow_symlinks=False)
                except OSError:
                    regular = False
                out[entry.path] = regular
                if regular:
                    keys[entry.path] = (dev, entry.inode())
                else:                   # a link (or a special file, refused when read)
                    try:
                        st = os.stat(entry.path)
                        keys[entry.path] = (st.st_dev, st.st_ino)
                    except OSError:
                        pass            # dangling: read_text says so
            elif entry.is_symlink():
                raise InputError("a symbolic link to a folder inside a demonstration folder: "
                                 "give the folder itself", entry.path)
            else:
                try:
                    sub = entry.stat(follow_symlinks=False).st_dev    # a mount point's differs
                except OSError as exc:
                    fail(exc)
                pending.append((entry.path, sub))
    return out, keys


def _listing(paths: Iterable[str | os.PathLike], notes: Listing | None = None
             ) -> tuple[list[str], list[bool]]:
    """The files of `paths` (a folder: its files named as `DEMO_SUFFIXES` say, sorted), each
    with whether the folder's listing saw a regular file (a path given itself: False, it is
    checked when read); a file met again is left out (`Listing.duplicates`, warned as a
    `ListingWarning` without `notes`). One stat per path given and per folder, none per
    file of a folder."""
    out: list[str] = []
    regular: list[bool] = []
    seen: dict[Any, str] = {}
    report = notes if notes is not None else Listing()
    dups = report.duplicates
    for p in paths:
        p = os.fspath(p)
        try:
            st = os.stat(p)
        except (OSError, ValueError):
            st = None
        if st is not None and stat.S_ISDIR(st.st_mode):
            before = len(report.skipped)
            found, keys = _walk(p, st.st_dev, report.skipped)
            if not found:
                skipped = report.skipped[before:]
                raise InputError("folder holds no demonstration files (names ending in "
                                 f"{', '.join(DEMO_SUFFIXES)})"
                                 + (f"; {len(skipped)} other file(s) skipped, such as "
                                    f"{token(os.path.basename(skipped[0]))}" if skipped else ""),
                                 str(p))
            get = keys.get
            for name in sorted(found):
                key = get(name)
                if key is not None:
                    first = seen.get(key)
                    if first is not None:
                        dups.append((name, first))
                        continue
                    seen[key] = name
                out.append(name)
                regular.append(found[name])
        elif st is not None or os.path.lexists(p):
            if st is not None:
                first = seen.get((st.st_dev, st.st_ino))
                if first is not None:
                    dups.append((p, first))
                    continue
                seen[(st.st_dev, st.st_ino)] = p
            out.append(p)           # not a folder: read_text says if it is not a regular file
            regular.append(False)
        else:
            raise InputError("no such file or folder", p)
    if notes is None and dups:
        import warnings
        for msg in report.messages():
            warnings.warn(msg, ListingWarning, stacklevel=3)
    return out, regular


def _files(paths: Iterable[str | os.PathLike]) -> list[str]:
    return _listing(paths)[0]


def read_demonstrations(paths: Iterable[str | os.PathLike], transitions: Iterable[str] = (),
                        notes: Listing | None = None) -> tuple[list[Demonstration], set[str]]:
    """Read files and folders of demonstrations (text or YAML by extension; in a folder only
    the files named as `DEMO_SUFFIXES` say, each file once: see `_listing`; `notes`
    collects what was skipped and met twice).

    Returns the demonstrations and the set of transition labels (given plus
    declared in YAML files).
    """
    given = set(transitions)
    trans = set(given)
    demos: list[Demonstration] = []
    text_files = []                     # (path, the listing saw a regular file)
    for f, listed in zip(*_listing(paths, notes)):
        if f.endswith((".yaml", ".yml")):
            ds, t = parse_yaml(_read(f, listed), f, given)
            trans |= t
            demos.extend(ds)
        else:
            text_files.append((f, listed))
    # Text files learn their transitions from the command line and YAML files.
    demos.extend(_parse_many(text_files, trans))
    if not demos:
        raise InputError("no demonstrations given")
    demos = [_mark(d, trans) for d in demos]
    # A declared transition that does not occur is allowed (a handful of demonstrations in
    # which nobody answered incorrectly; a single held-out file): `checks` warns at learning.
    check_labels(demos, trans)
    for d in demos:
        if not d.robot_actions:
            raise InputError("demonstration has no non-transition (robot) action; "
                             f"transitions are {sorted(trans)}", d.source)
    names: dict[str, str] = {}
    for d in demos:
        if d.name in names and names[d.name] != d.source:
            d.name = f"{d.name}@{d.source}"
        names[d.name] = d.source
    return demos, trans


def _read(f: Path | str, listed: bool = False) -> str:
    """A regular UTF-8 file (`tcg_bt.files.read_text`): a FIFO, a device, an unreadable
    file or bytes that are not UTF-8 are errors naming the file. `listed`: a folder's
    listing saw a regular file there (`tcg_bt.files.read_listed_text` spares a stat)."""
    return read_listed_text(f, "file") if listed else read_text(f, "file")


def _parse_many(files: list[tuple[str, bool]], trans: set[str]) -> list[Demonstration]:
    # Serial on purpose: measured, a process pool loses more to pickling than it gains.
    # The cyclic garbage collector is paused meanwhile: these objects hold no cycles, and
    # its full passes over millions of young actions made reading grow faster than linearly.
    enabled = gc.isenabled()
    gc.disable()
    try:
        return [parse_text(_read(p, listed), p, trans) for p, listed in files]
    finally:
        if enabled:
            gc.enable()


def _mark(demo: Demonstration, transitions: set[str]) -> Demonstration:
    if all(a.transition == (a.label in transitions) for a in demo.actions):
        return demo
    actions = [Action(a.label, a.start, a.end, a.label in transitions, a.index) for a in demo.actions]
    return Demonstration(demo.name, actions, demo.source)


class DemonstrationStream:
    """Demonstrations read one at a time, so that memory need not hold the whole set.

    `iter_demonstrations(paths, transitions)` makes one. Building it lists the files and
    reads the YAML files, which may declare transitions for every file: so
    `stream.transitions` is the complete set (what `read_demonstrations` returns second)
    before the first text file is read. Iterating then yields each demonstration exactly
    as `read_demonstrations` would list it (same order, same transition marks, same
    renaming of clashing names), and it raises the same `InputError`s in the same order:
    a file's error when that file is reached, the checks on the whole set (a reserved or
    empty label, a demonstration left without robot actions by another file's
    transitions) after the last file, before the iteration ends, so a consumer that runs to the end never learns from a set
    `read_demonstrations` would refuse. A stream can be iterated more than once
    (each pass reads the files again); labels are interned, one string per label.
    With several YAML files their demonstrations are parsed twice (once for the
    transitions they declare), with one they are kept from the first parse.
    `stream.listing` (a `Listing`) says which files of the folders were skipped and
    which were met twice (read once).
    """

    def __init__(self, paths: Iterable[str | os.PathLike], transitions: Iterable[str] = ()):
        self._given = set(transitions)
        paths = list(paths)
        self.listing = Listing()        # files of the folders skipped, files met twice
        files, regular = _listing(paths, self.listing)
        self._text = [f for f in files if not f.endswith((".yaml", ".yml"))]
        # per text file: the listing saw a regular file (`read_listed_text` spares a stat)
        self._regular = regular if len(self._text) == len(files) else \
            [r for f, r in zip(files, regular) if not f.endswith((".yaml", ".yml"))]
        self._yaml = [f for f in files if f.endswith((".yaml", ".yml"))] \
            if len(self._text) < len(files) else []
        self._kept: list[Demonstration] | None = None
        trans = set(self._given)
        watch: set[str] = set()         # the names that may clash: only these are remembered
        for f in self._yaml:
            ds, t = parse_yaml(_read(f), f, self._given)
            trans |= t
            watch.update(d.name for d in ds)
            if len(self._yaml) == 1:
                self._kept = ds
        if not files:
            raise InputError("no demonstrations given")
        self._stems = _stems(self._text)
        if len(set(self._stems)) < len(self._stems):      # stems of several files
            watch.update(stem for stem, n in Counter(self._stems).items() if n > 1)
        if "@" in "".join(self._stems):                     # a renamed name has an '@'
            watch.update(stem for stem in self._stems if "@" in stem)
        try:
            check_labels([], trans)
        except InputError:
            # learning refuses a reserved transition label before it reads a demonstration;
            # the list reader names the first file that uses it: on this fatal path, ask it
            read_demonstrations(paths, self._given, Listing())
            raise
        self._watch = watch
        self.transitions: set[str] = trans
        self.files = len(files)
        self.demonstrations = 0         # how many the latest pass yielded

    def _yaml_items(self) -> Iterator[tuple[Demonstration, bool]]:
        """The YAML files' demonstrations, each with False (not from a text file: its marks
        are checked against every transition label known)."""
        for d in self._kept if self._kept is not None else (
                d for f in self._yaml for d in parse_yaml(_read(f), f, self._given)[0]):
            yield d, False

    def _text_items(self, raw: bool = False, sink: Callable[..., bool] | None = None,
                    direct: dict | None = None, known: set | None = None
                    ) -> Iterator[tuple[Any, "_Plan | None"]]:
        """The text files' demonstrations in order, each with its plan or None (with `raw`,
        `Planned` items where a plan is given). With a `sink`, a planned file whose plan is
        in `direct` (checked, nothing refused) goes to `sink(plan, flags, starts, ends, path)`
        at once and is counted as yielded, unless the sink returns False. A new plan with a
        robot action whose (label, transition) pairs are all in `known` (the pairs checked,
        while nothing was refused) goes into `direct` here, as `_pass` would put it."""
        trans = self.transitions
        flags_of: dict[_Plan, tuple[bool, ...]] = {}
        sinking = raw and sink is not None
        lt = operator.lt
        for p, stem, listed in zip(self._text, self._stems, self._regular):
            # `_read(p, listed)` written out: one frame fewer per file
            text = read_listed_text(p, "file") if listed else read_text(p, "file")
            found = _planned(text)
            if found is None:
                yield _parse_text_careful(text, p, trans, stem), None
                continue
            plan, starts, ends = found
            if sinking:
                flags = direct.get(plan)        # a plan in `direct` has a robot action
                if flags is None and known:
                    flags = flags_of.get(plan)
                    if flags is None:
                        flags = flags_of[plan] = tuple(map(trans.__contains__, plan.labels))
                    if False in flags and known.issuperset(zip(plan.labels, flags)):
                        direct[plan] = flags
                    else:
                        flags = None
                if flags is not None and all(map(lt, starts, starts[1:])) \
                        and sink(plan, flags, starts, ends, p):
                    self.demonstrations += 1
                    continue
            flags = flags_of.get(plan)
            if flags is None:
                flags = flags_of[plan] = tuple(map(trans.__contains__, plan.labels))
            if False not in flags:
                yield _parse_text_careful(text, p, trans, stem), None   # it says what is wrong
            elif raw and all(map(operator.lt, starts, starts[1:])):
                yield _new_tuple(Planned, (plan, flags, starts, ends, p)), plan
            else:
                yield _built(plan, starts, ends, flags, p, stem)

    def _text_demos(self) -> Iterator[Demonstration]:
        """The text files, in order (`tcg_bt.parallel` parses them on several processes)."""
        for d, _ in self._text_items():
            yield d

    def __iter__(self) -> Iterator[Demonstration]:
        return self._pass(False)

    def planned(self) -> Iterator["Demonstration | Planned"]:
        """A pass as iterating makes it, with the same checks and errors, except that a text
        file whose lines are in time order comes as `Planned` (its plan and times, no
        Demonstration built; names are not renamed, as counting does not read them):
        what `tcg_bt.counting` counts fast."""
        return self._pass(True)

    def _pass(self, raw: bool, sink: Callable[..., bool] | None = None) -> Iterator[Any]:
        """A pass over the demonstrations (`__iter__`); `raw`: see `planned`; `sink`: planned
        files whose plan was seen and checked go to it instead (`_text_items`)."""
        trans = self.transitions
        direct: dict[_Plan, tuple[bool, ...]] = {}  # plans a sink may take straight from
        # `_text_items`, with their transition marks
        # name -> source, to rename clashes as read_demonstrations does; a name that is in no
        # YAML file, no other file's stem and has no '@' can clash with nothing: not kept
        names: dict[str, str] = {}
        watch = self._watch
        robotless: str | None = None    # source of the first demonstration left without robot actions
        labels: set[tuple[str, bool]] = set()   # (label, transition) pairs checked, as check_labels
        refused: InputError | None = None       # the first label check_labels would refuse
        checked: set[_Plan] = set()     # plans whose (label, transition) pairs are in `labels`
        self.demonstrations = 0
        # each demonstration with False (from a YAML file), None (from a text file) or its
        # plan (from a text file, its actions in the plan's order: `_parse_text_fast`); text
        # files were parsed with every transition label known, so their marks are right and
        # they have a robot action. With `raw`, a planned file comes as `Planned`.
        # the pairs in `labels` while nothing is refused nor left without robot actions (else
        # empty): `_text_items` puts a plan of these pairs only into `direct` by itself
        known: set[tuple[str, bool]] = set()
        texts = self._text_items(raw, sink, direct, known) if sink is not None else self._text_items(raw)
        for d, plan in itertools.chain(self._yaml_items(), texts):
            if plan is False:
                d = _mark(d, trans)
                if robotless is None and not any(not a.transition for a in d.actions):
                    robotless = d.source
                    known.clear()
                plan = None
            if plan is not None:        # its pairs are the plan's under `trans`: checked once
                if plan in checked:
                    pass
                elif refused is None:
                    pairs = list(zip(plan.labels, map(trans.__contains__, plan.labels)))
                    if not labels.issuperset(pairs):
                        try:
                            for label, transition in pairs:     # as check_labels, in order
                                check_label(label, transition, d.source)
                        except InputError as exc:
                            refused = exc
                            direct.clear()      # after a refusal nothing more is counted
                        labels.update(pairs)
                        if refused is None and robotless is None:
                            known.update(pairs)
                        else:
                            known.clear()
                    if refused is None:
                        checked.add(plan)
                        if robotless is None:
                            direct[plan] = tuple(map(trans.__contains__, plan.labels))
                if raw and type(d) is Planned:
                    if robotless is None and refused is None:
                        self.demonstrations += 1
                        yield d
                    continue
            elif refused is None and not labels.issuperset((a.label, a.transition) for a in d.actions):
                try:
                    check_labels([d])                   # in action order: the same first error
                except InputError as exc:
                    refused = exc
                    direct.clear()
                labels.update((a.label, a.transition) for a in d.actions)
                if refused is None and robotless is None:
                    known.update((a.label, a.transition) for a in d.actions)
                else:
                    known.clear()
            if d.name in names and names[d.name] != d.source:
                d.name = f"{d.name}@{d.source}"
                names[d.name] = d.source
            elif d.name in watch:
                names[d.name] = d.source
            if robotless is None and refused is None:   # after a refusal, read on only for the
                self.demonstrations += 1                # files' own errors, raised first
                yield d
        if refused is not None:
            raise refused
        if robotless is not None:
            raise InputError("demonstration has no non-transition (robot) action; "
                             f"transitions are {sorted(trans)}", robotless)


def iter_demonstrations(paths: Iterable[str | os.PathLike], transitions: Iterable[str] = ()
                        ) -> DemonstrationStream:
    """Read files and folders of demonstrations one at a time (see `DemonstrationStream`).

    `stream = iter_demonstrations(paths, t)` then `learn(stream, stream.transitions)`
    learns what `learn(*read_demonstrations(paths, t))` learns.
    """
    return DemonstrationStream(paths, transitions)
