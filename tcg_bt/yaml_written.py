"""YAML read as written: a demonstration file's labels and names are the text written
(`1`, `null`, `yes` are labels), its times read as YAML numbers only where one is asked for.

Why a module of its own: a document read as written is not a document's values (what
`tcg_bt.yaml_reading.load_yaml` builds), yet must go through the same parser and the
same limits on aliases, without a node graph of the whole file (which took ten times its
memory): `load_written` hands each collection to the reader as soon as it ends, so a
big demonstration file's actions are read one at a time (`tcg_bt.demonstrations.yaml_format`).
"""
from __future__ import annotations

import operator
import re
from array import array
from typing import Any, Callable

import yaml

from .errors import InputError
from .yaml_reading import EventConstructor, LimitedLoader, yaml_error

_STR = "tag:yaml.org,2002:str"
_NO_KEY = object()          # a mapping waiting for its next key


class Quoted(str):
    """A scalar's text written quoted, or tagged `!!str` (`load_written`): text, whatever it
    says (a plain scalar is an exact `str`, its type not yet decided)."""

    __slots__ = ()


class Tagged(str):
    """A scalar's text written with an explicit tag (`!!int 5`), the tag in `tag`."""

    tag: str


class Written:
    """A collection as written (`load_written`): `items` in order (a mapping's are (key, value)
    pairs, keys of any kind, a repeated key kept for the reader to name), the 1-based `line`
    of its start and, in `lines`, of each item (a mapping's: of its key; of its values in
    `value_lines`)."""

    __slots__ = ("mapping", "items", "line", "lines", "value_lines", "anchor", "where", "key",
                 "key_line")

    def __init__(self, mapping: bool, line: int, anchor: str | None, where: Any) -> None:
        self.mapping, self.line, self.anchor, self.where = mapping, line, anchor, where
        self.items: list = []
        self.lines = array("I")
        self.value_lines = array("I") if mapping else None
        self.key: Any = _NO_KEY
        self.key_line = 0


def load_written(text: str | bytes, path: str | None, make: Callable[[tuple, Written], Any],
                 prefix: str = "not valid YAML", error=InputError) -> tuple[Any, int]:
    """A one-document YAML text as written, and the line of its root (None if empty): scalars
    as their text (a plain one a `str`, else `Quoted` or `Tagged`; `written_value` reads it),
    each collection given to `make(path, written)` once read whole (the keys and indexes from
    the root to it), its value what `make` returns. The limits of `load_yaml` on aliases,
    without its checks of keys: the reader names a repeated or odd key with its field. Built
    as the events arrive, as `load_yaml` is (a demonstration file: `yaml_format`)."""
    loader = LimitedLoader(text)
    try:
        return _WrittenConstructor(loader, make).document_as_written()
    except yaml.YAMLError as exc:
        raise yaml_error(exc, path, prefix, error) from None
    except RecursionError:
        raise error(f"{prefix}: nested too deeply", path) from None
    finally:
        loader.dispose()


_where = operator.attrgetter("where")


class _WrittenConstructor(EventConstructor):
    """`EventConstructor`'s anchors and aliases, with scalars and collections as written."""

    def document_as_written(self) -> tuple[Any, int | None]:
        get = self.loader.get_event
        get()                                   # StreamStartEvent
        ev = self.loader.peek_event()
        if ev.__class__ is yaml.StreamEndEvent:
            return None, None
        get()                                   # DocumentStartEvent
        line = self.loader.peek_event().start_mark.line + 1
        value = self._written()
        get()                                   # DocumentEndEvent
        ev = get()
        if ev.__class__ is not yaml.StreamEndEvent:
            raise yaml.composer.ComposerError("expected a single document in the stream", None,
                                              "but found another document", ev.start_mark)
        return value, line

    def _written(self) -> Any:
        get = self.loader.get_event
        make = self.make
        stack: list[Written] = []
        top: Written | None = None
        scalar_event, alias_event = yaml.ScalarEvent, yaml.AliasEvent
        seq_start, map_start = yaml.SequenceStartEvent, yaml.MappingStartEvent
        while True:
            ev = get()
            cls = ev.__class__
            if cls is scalar_event:
                tag = ev.tag
                if ev.implicit[0] and (tag is None or tag == "!"):
                    value: Any = ev.value
                elif tag is None or tag == "!" or tag == _STR:
                    value = Quoted(ev.value)
                else:
                    value = Tagged(ev.value)
                    value.tag = tag
                if ev.anchor is not None:
                    self._anchor(ev.anchor, value, False, ev.start_mark)
                line = ev.start_mark.line + 1
            elif cls is alias_event:
                value, _, mark = self._alias(ev)
                line = mark.line + 1
            elif cls is seq_start or cls is map_start:
                if ev.anchor is not None:
                    self._check_anchor(ev.anchor, ev.start_mark)
                    self.open_anchors[ev.anchor] = ev.start_mark
                where = None if top is None else top.key if top.mapping else len(top.items)
                if top is not None:
                    stack.append(top)
                top = Written(cls is map_start, ev.start_mark.line + 1, ev.anchor, where)
                continue
            else:                               # the end of the open collection
                frame = top
                line = frame.line
                value = make((*map(_where, stack[1:]), frame.where) if stack else (), frame)
                if frame.anchor is not None:
                    del self.open_anchors[frame.anchor]
                    self.anchors[frame.anchor] = (value, True, ev.start_mark)
                top = stack.pop() if stack else None
            if top is None:
                return value
            if not top.mapping:
                top.items.append(value)
                top.lines.append(line)
            elif top.key is _NO_KEY:
                top.key = value
                top.key_line = line
            else:
                top.items.append((top.key, value))
                top.lines.append(top.key_line)
                top.value_lines.append(line)
                top.key = _NO_KEY


_DECIMAL = re.compile(r"[-+]?(?:[0-9]+\.[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?\Z")
_VALUE_LOADER: list = []                # one loader, made when first needed


def written_value(text: str) -> Any:
    """The Python value of a scalar read as written (plain `'.nan'` is NaN, `'3'` is 3,
    `Tagged` as its tag says, `Quoted` is text), through the integer limit; a YAML error
    (a `YAMLLimitError` beyond the limit) if it cannot be read."""
    cls = text.__class__
    if cls is Quoted:
        return text
    if cls is str and _DECIMAL.match(text):         # the common case of times
        return float(text)
    if not _VALUE_LOADER:
        _VALUE_LOADER.append(LimitedLoader(""))
    loader = _VALUE_LOADER[0]
    tag = yaml.resolver.Resolver.resolve(loader, yaml.ScalarNode, text, (True, False)) \
        if cls is str else text.tag
    node = yaml.ScalarNode(tag, str(text), None, None)
    try:
        return loader.construct_object(node)
    finally:
        loader.constructed_objects.clear()
