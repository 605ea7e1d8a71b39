"""YAML written as tcg-bt writes every file it saves: plain data, block style where
PyYAML's `default_flow_style=None` puts it, never an anchor or an alias.

Why a module of its own: a big model is written from its data as the emitter takes the
events (`_events`), never through a node graph of the whole model (ten times its text),
with the same output as `yaml.dump(d, sort_keys=False, default_flow_style=None,
width=100)`; a text that is not UTF-8 (a file name read with surrogate escapes) is
written with backslash escapes. What is written always loads back within
`tcg_bt.yaml_reading`'s limits (no aliases).
"""
from __future__ import annotations

import math
from typing import Any, Iterator

import yaml

# libyaml's C dumper when present: same output, several times faster (loading: tcg_bt.yaml_reading).
_Dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


class _PlainDumper(_Dumper):
    """Never writes anchors and aliases (shared objects are written out each time), so a model
    that is saved always loads back within the loader's alias budget (`tcg_bt.yaml_reading`)."""

    def ignore_aliases(self, data) -> bool:
        return True


def dump_yaml(d: Any) -> str:
    """The YAML text of plain data `d`. A text that is not UTF-8 (a file name read with
    Python's surrogate escapes, such as b'x\\xff.txt') is written with backslash escapes
    ('x\\xff.txt')."""
    try:
        return _dump(d)
    except UnicodeEncodeError:
        return _dump(_escaped(d))


def _dump(d: dict) -> str:
    try:
        text = yaml.emit(_events(d), Dumper=_PlainDumper, width=100)
    except _Unusual:
        text = yaml.dump(d, Dumper=_PlainDumper, sort_keys=False, default_flow_style=None, width=100)
    text.encode("utf-8")        # the pure-Python emitter leaves surrogates for the writer to find
    return text


class _Unusual(Exception):
    """A value `_events` does not write (not plain model data): `yaml.dump` writes it."""


_TAG = "tag:yaml.org,2002:"
_SCALAR_EVENT = yaml.ScalarEvent


def _scalar(v: Any) -> tuple[str, str] | None:
    """(tag, text) of a scalar as the safe representer writes it; None for a collection."""
    t = v.__class__
    if t is str:
        return _TAG + "str", v
    if t is float:
        if v != v:
            return _TAG + "float", ".nan"
        if v in (math.inf, -math.inf):
            return _TAG + "float", ".inf" if v > 0 else "-.inf"
        text = repr(v).lower()
        if "." not in text and "e" in text:
            text = text.replace("e", ".0e", 1)
        return _TAG + "float", text
    if t is int:
        return _TAG + "int", str(v)
    if t is bool:
        return _TAG + "bool", "true" if v else "false"
    if v is None:
        return _TAG + "null", "null"
    if t is dict or t is list:
        return None
    raise _Unusual(t.__name__)


def _events(d: Any) -> Iterator[yaml.Event]:
    """The events `yaml.dump(d, sort_keys=False, default_flow_style=None)` emits for plain data,
    made as the emitter takes them: no node graph of the whole model (ten times its text)."""
    resolver = yaml.resolver.Resolver()
    resolve = resolver.resolve
    scalar_node = yaml.ScalarNode
    implicit_of: dict[tuple[str, str], tuple[bool, bool]] = {}

    def scalar(tag: str, text: str) -> yaml.ScalarEvent:
        key = (tag, text)
        implicit = implicit_of.get(key)
        if implicit is None:
            implicit = (tag == resolve(scalar_node, text, (True, False)),
                        tag == resolve(scalar_node, text, (False, True)))
            if len(implicit_of) < 4096:
                implicit_of[key] = implicit
        return _SCALAR_EVENT(None, tag, implicit, text)

    yield yaml.StreamStartEvent()
    yield yaml.DocumentStartEvent()
    stack: list[Iterator] = []
    top = d
    while True:
        if top is not None and top.__class__ in (dict, list):   # open a collection
            items = list(top.items()) if top.__class__ is dict else top
            flat = all(_scalar(x) is not None for pair in items
                       for x in (pair if top.__class__ is dict else (pair,)))
            if top.__class__ is dict:
                yield yaml.MappingStartEvent(None, _TAG + "map", True, flow_style=flat)
                stack.append(iter([x for pair in items for x in pair]))
            else:
                yield yaml.SequenceStartEvent(None, _TAG + "seq", True, flow_style=flat)
                stack.append(iter(items))
            stack.append(top)
        else:
            found = _scalar(top)
            yield scalar(*found)
        while stack:                                            # the next value to write
            nxt = next(stack[-2], _END)
            if nxt is not _END:
                top = nxt
                break
            done = stack.pop()
            stack.pop()
            yield yaml.MappingEndEvent() if done.__class__ is dict else yaml.SequenceEndEvent()
        else:
            break
    yield yaml.DocumentEndEvent()
    yield yaml.StreamEndEvent()


_END = object()


def _escaped(v: Any) -> Any:
    """`v` with every text that cannot be UTF-8 (lone surrogates) in backslash escapes."""
    if isinstance(v, str):
        try:
            v.encode("utf-8")
            return v
        except UnicodeEncodeError:
            return v.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace") \
                if _bytes_only(v) else v.encode("utf-8", "backslashreplace").decode("utf-8")
    if isinstance(v, dict):
        return {_escaped(k): _escaped(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_escaped(x) for x in v]
    return v


def _bytes_only(text: str) -> bool:
    """Its surrogates are all escapes of single bytes (U+DC80..U+DCFF, from surrogateescape)."""
    return all(not 0xD800 <= ord(c) <= 0xDFFF or 0xDC80 <= ord(c) <= 0xDCFF for c in text)
