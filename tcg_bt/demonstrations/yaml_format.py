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
import sys
from pathlib import Path
from typing import Iterable, Sequence

import yaml

from ..errors import InputError
from ..files import ScalarReader, compose_yaml, token
from .demonstration import Action, Demonstration, check_time, checked_demonstration

DEMOS_FORMAT = "tcg-bt-demos/1"


def _yaml_line(node) -> int | None:
    mark = getattr(node, "start_mark", None)
    return mark.line + 1 if mark is not None else None


def _text(node, path: str, fld: str) -> str:
    """A scalar node's text as written (labels, names, keys): anything else is an error."""
    if not isinstance(node, yaml.ScalarNode):
        raise InputError(f"expected a label or name, got a {'list' if isinstance(node, yaml.SequenceNode) else 'mapping'}",
                         path, _yaml_line(node), fld)
    return node.value


_MERGE = "tag:yaml.org,2002:merge"


def _mapping(node, path: str, fld: str) -> dict:
    """A mapping node's entries by key text; keys must be scalars and unique. A merge key
    (`<<: *base`, `<<: [*a, *b]`) adds the entries of its mappings that the node does not
    have, as the safe loader merges them (the first of a list wins); without it a
    demonstration written with one was refused as "missing list 'actions'"."""
    out: dict[str, object] = {}
    merges = []
    for k, v in node.value:
        key = _text(k, path, f"{fld}{'.' if fld else ''}<key>")
        if key == "<<" and (not k.style or k.tag == _MERGE):     # plain: libyaml says ''
            merges.append(v)
            continue
        if key in out:
            raise InputError(f"duplicate key {token(key)}", path, _yaml_line(k), fld or key)
        out[key] = v
    for v in merges:
        for src in (v.value if isinstance(v, yaml.SequenceNode) else [v]):
            if not isinstance(src, yaml.MappingNode):
                raise InputError("expected a mapping or list of mappings for merging", path,
                                 _yaml_line(src), fld or "<<")
            for key, value in _mapping(src, path, fld).items():
                out.setdefault(key, value)
    return out


def parse_yaml(text: str, path: str, transitions: Iterable[str] = ()) -> tuple[list[Demonstration], set[str]]:
    """Parse a YAML demonstration file; returns the demonstrations and the transition labels.

    Through `tcg_bt.files.compose_yaml` (C parser, alias budget); keys, names and labels must
    be scalars, times numbers within `MAX_SECONDS`.
    """
    enabled = gc.isenabled()
    gc.disable()            # as the list reader does (`stream`): a big file's node graph is millions of young objects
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
                times.append(check_time(t, path, aline, f"{fld}.{what}"))
            if times[1] < times[0]:
                raise InputError(f"{token(label)} ends at {times[1]} before it starts at {times[0]}",
                                 path, aline, f"{fld}.end")
            k = counts.get(label, 0)
            counts[label] = k + 1
            actions.append(Action(sys.intern(label), times[0], times[1], label in trans, k))
        demos.append(checked_demonstration(name, actions, trans, path, dline))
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

