"""YAML read with limits, from the parser's events as they come (models, demonstrations,
parameter and goal files).

Why a module of its own: every YAML file tcg-bt reads comes from someone else, and
PyYAML's loaders build a node graph of the whole document first (ten times the data's
memory) and follow aliases without bound. Here: libyaml's C parser when present (fast
on big files; it also caps nesting at 1,000 levels), the safe constructor's data (no
Python objects), at most `MAX_ALIASES` alias references and no recursive alias (a 3 KB
"billion laughs" file is refused at once), no duplicate keys, integers of at most
`MAX_INT_DIGITS` digits, merge keys copying at most `MAX_MERGED` entries.

`load_yaml` builds a document's values (a model, a parameter file) and `load_written` a
document as written (`tcg_bt.yaml_written`: a demonstration file, whose labels are text
whatever they look like), each handing every collection to the reader as soon as it
ends, never the whole document as YAML data. Either reads a text, bytes, or a `tcg_bt.files.CheckedReader`
(a file piece by piece, whose fault, if any, is the error).
"""
from __future__ import annotations

import re
from array import array
from typing import Any, Callable

import yaml

from .errors import InputError
from .files import CheckedReader
from .limits import MAX_ALIASES, MAX_INT_DIGITS, MAX_MERGED, token

_Base = getattr(yaml, "CSafeLoader", None) or yaml.SafeLoader
_MERGE = "tag:yaml.org,2002:merge"
_INT = "tag:yaml.org,2002:int"


class YAMLLimitError(yaml.YAMLError):
    """A YAML document beyond a limit (aliases, duplicate keys, digits)."""

    def __init__(self, problem: str, mark=None):
        super().__init__(problem)
        self.problem = problem
        self.problem_mark = mark


class LimitedLoader(_Base):
    """The safe loader with duplicate keys refused and integers limited in digits."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, Any] = {}
            for key_node, _ in node.value:
                if key_node.tag == _MERGE:
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.setdefault(key, key_node)
                except TypeError:
                    raise YAMLLimitError("a mapping key must be a scalar", key_node.start_mark) from None
                if first is not key_node:
                    raise YAMLLimitError(f"duplicate key {token(key)} (first on line "
                                         f"{first.start_mark.line + 1})", key_node.start_mark)
        return super().construct_mapping(node, deep=deep)

    def construct_object(self, node, deep=False):
        """The safe constructor's value; a scalar it cannot read (`!!float abc`, a date
        `2001-02-30`, `!!bool maybe`, `!!int ''`) is a YAML error at its line, where the
        safe loader raises Python's own ValueError, KeyError or IndexError."""
        try:
            return super().construct_object(node, deep=deep)
        except (ValueError, TypeError, KeyError, IndexError, AttributeError, OverflowError):
            if not isinstance(node, yaml.ScalarNode):
                raise
            kind = node.tag.rsplit(":", 1)[-1]
            raise yaml.constructor.ConstructorError(
                None, None, f"cannot read {token(node.value)} as {kind}", node.start_mark) from None

    def construct_limited_int(self, node):
        # hexadecimal digits too: 0xFFFF... is as long an integer as its digits say
        digits = sum(c in "0123456789abcdefABCDEF" for c in node.value.partition("0x")[2]
                     or node.value)
        if digits > MAX_INT_DIGITS:
            raise YAMLLimitError(f"integer of {digits} digits (at most {MAX_INT_DIGITS})",
                                 node.start_mark)
        return super().construct_yaml_int(node)


LimitedLoader.add_constructor(_INT, LimitedLoader.construct_limited_int)
LimitedLoader.add_constructor("tag:yaml.org,2002:map", LimitedLoader.construct_yaml_map)


def yaml_error(exc: yaml.YAMLError, path: str | None, prefix: str, error=InputError):
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc).split("\n", 1)[0]
    return error(f"{prefix}: {problem}", path, mark.line + 1 if mark is not None else None)


def load_yaml(text: "str | bytes | CheckedReader", path: str | None, prefix: str = "not valid YAML", error=InputError,
              make: Callable[[tuple, dict], Any] | None = None) -> Any:
    """The Python data of a one-document YAML text, through the limits of this module.

    Constructed as the parser's events arrive (`EventConstructor`), never through a node
    graph of the whole document: time and memory follow the data, not YAML's machinery.
    Equal strings are one object (the first `_MEMO` of them). `make(path, mapping)`: what
    each mapping becomes once read whole, given the keys and indexes from the root to it (a
    model shares equal table counts and keeps edges in slots: `tcg_bt.model.model_file`)."""
    loader = LimitedLoader(text)
    try:
        data = EventConstructor(loader, make).document()
    except yaml.YAMLError as exc:
        _check_read(text, error)
        raise yaml_error(exc, path, prefix, error) from None
    except RecursionError:      # the pure-Python parser, without libyaml's nesting cap
        _check_read(text, error)
        raise error(f"{prefix}: nested too deeply", path) from None
    except Exception:
        _check_read(text, error)
        raise
    finally:
        loader.dispose()
    _check_read(text, error)
    return data


def _check_read(source: Any, error) -> None:
    """The fault of a `CheckedReader` source, if it had one: it ended the input there, so it
    comes before whatever the parser made of the truncated text."""
    fault = getattr(source, "error", None)
    if fault is not None:
        if isinstance(fault, error):
            raise fault from None
        raise error(fault.reason, fault.path, fault.line, fault.field) from None


_T = "tag:yaml.org,2002:"
_STR, _NULL, _BOOL, _FLOAT = _T + "str", _T + "null", _T + "bool", _T + "float"
_SEQ, _MAP, _SET, _OMAP, _PAIRS = _T + "seq", _T + "map", _T + "set", _T + "omap", _T + "pairs"
_SCALAR_TAGS = {_STR, _INT, _FLOAT, _BOOL, _NULL, _T + "binary", _T + "timestamp"}
# exactly the plain scalars that YAML 1.1 (PyYAML's resolver) reads as these numbers
_FAST_FLOAT = re.compile(r"[-+]?[0-9]+\.[0-9]*(?:[eE][-+][0-9]+)?\Z|\.[0-9]+(?:[eE][-+][0-9]+)?\Z")
_FAST_INT = re.compile(r"[-+]?(?:0|[1-9][0-9]*)\Z")
_MEMO = 1 << 15             # distinct strings made one object: the labels and field names come
                            # first and repeat; a big table's context keys are each met once
_NO_KEY = object()          # a mapping frame waiting for its next key
_MERGE_KEY = object()       # ... whose pending key is a merge key (<<)
_SEQ_FRAME, _MAP_FRAME = 1, 2


class _Frame:
    """An open collection: its data so far and what its start event said."""

    __slots__ = ("kind", "data", "anchor", "tag", "mark", "key", "key_mark", "lines", "merges",
                 "where", "kinds")

    def __init__(self, kind, data, anchor, tag, mark, where):
        self.kind, self.data, self.anchor, self.tag, self.mark = kind, data, anchor, tag, mark
        self.key = _NO_KEY
        self.key_mark = None
        # each key's line (for a duplicate's message), 4 bytes each: no int objects
        self.lines: array | None = array("I") if kind == _MAP_FRAME else None
        self.merges: dict | None = None
        self.where = where          # its key or index in the collection holding it
        self.kinds: list | None = None


class EventConstructor:
    """The safe constructor's data (`yaml.safe_load`) built from the parser's events, with
    this module's limits: duplicate keys, keys that are not scalars, integers of more than
    `MAX_INT_DIGITS` digits, more than `MAX_ALIASES` alias references to collections, a
    recursive alias, merge keys (<<) as the safe loader reads them (copying at most
    `MAX_MERGED` entries). Iterative: any depth the parser lets through is fine. Errors are
    the YAML errors of the node at fault (its line), as the safe loader gives them."""

    def __init__(self, loader, make: Callable[[tuple, dict], Any] | None = None) -> None:
        self.loader = loader
        self.make = make
        self.strings: dict[str, str] = {}
        self.plain: dict[str, Any] = {}           # plain scalar -> its str, None or bool
        self.anchors: dict[str, tuple[Any, bool, Any]] = {}   # name -> (value, collection?, mark)
        self.open_anchors: dict[str, Any] = {}
        self.aliases = 0
        self.merged = 0

    def document(self) -> Any:
        get = self.loader.get_event
        get()                                   # StreamStartEvent
        ev = get()
        if ev.__class__ is yaml.StreamEndEvent:
            return None
        value = self._value()
        get()                                   # DocumentEndEvent
        ev = get()
        if ev.__class__ is not yaml.StreamEndEvent:
            raise yaml.composer.ComposerError("expected a single document in the stream", None,
                                              "but found another document", ev.start_mark)
        return value

    def _scalar(self, ev, key: bool) -> Any:
        tag = ev.tag
        value = ev.value
        if tag is None or tag == "!":
            if ev.implicit[0]:
                hit = self.plain.get(value, self)
                if hit is not self:
                    return hit
                if _FAST_FLOAT.match(value):
                    return float(value)
                if _FAST_INT.match(value):
                    if len(value.lstrip("+-")) > MAX_INT_DIGITS:
                        raise YAMLLimitError(f"integer of {len(value.lstrip('+-'))} digits "
                                             f"(at most {MAX_INT_DIGITS})", ev.start_mark)
                    return int(value)
                tag = self.loader.resolve(yaml.ScalarNode, value, (True, False))
                if tag == _STR:
                    if len(self.plain) < _MEMO:
                        self.plain[value] = value
                    return value
                if tag == _MERGE and key:
                    return _MERGE_KEY
                if tag in (_NULL, _BOOL):
                    out = self._construct_scalar(ev, tag)
                    self.plain[value] = out
                    return out
            else:
                return self._string(value)
        elif tag == _STR:
            return self._string(value)
        elif tag == _MERGE and key:
            return _MERGE_KEY
        return self._construct_scalar(ev, tag)

    def _string(self, value: str) -> str:
        hit = self.strings.get(value)
        if hit is not None:
            return hit
        if len(self.strings) < _MEMO:
            self.strings[value] = value
        return value

    def _construct_scalar(self, ev, tag: str) -> Any:
        node = yaml.ScalarNode(tag, ev.value, ev.start_mark, ev.end_mark, ev.style)
        try:
            return self.loader.construct_object(node)
        finally:
            self.loader.constructed_objects.pop(node, None)

    def _value(self) -> Any:
        """The value whose first event is next (a scalar, an alias or a whole collection)."""
        get = self.loader.get_event
        stack: list[_Frame] = []
        top: _Frame | None = None
        scalar_event, alias_event = yaml.ScalarEvent, yaml.AliasEvent
        seq_start, map_start = yaml.SequenceStartEvent, yaml.MappingStartEvent
        while True:
            ev = get()
            cls = ev.__class__
            wants_key = top is not None and top.kind == _MAP_FRAME and top.key is _NO_KEY
            if cls is scalar_event:
                value = self._scalar(ev, wants_key)
                if ev.anchor is not None:
                    self._anchor(ev.anchor, value, False, ev.start_mark)
                mark = ev.start_mark
                collection = False
            elif cls is alias_event:
                value, collection, mark = self._alias(ev)
                if value is _MERGE_KEY and not wants_key:       # an anchored merge key
                    raise yaml.constructor.ConstructorError(
                        None, None, f"could not determine a constructor for the tag {_MERGE!r}", mark)
            elif cls is seq_start or cls is map_start:
                if top is not None:
                    stack.append(top)
                top = self._open(ev, cls is seq_start, top)
                continue
            else:                               # the end of the open collection
                frame = top
                value = self._finish(frame, stack)
                mark = frame.mark
                collection = True
                if frame.anchor is not None:
                    del self.open_anchors[frame.anchor]
                    self.anchors[frame.anchor] = (value, True, frame.mark)
                top = stack.pop() if stack else None
                wants_key = top is not None and top.kind == _MAP_FRAME and top.key is _NO_KEY
            if top is None:
                return value
            if top.kind == _SEQ_FRAME:
                top.data.append(value)
                if top.kinds is not None:
                    top.kinds.append((value if collection else None, mark))
            elif wants_key:
                self._key(top, value, mark, ev.value if cls is scalar_event else "<<")
            elif top.key is _MERGE_KEY:
                if top.merges is None:
                    top.merges = {}
                top.merges.pop(top.key_mark, None)   # the last merge key of one name wins
                top.merges[top.key_mark] = (value, collection, mark)
                top.key = _NO_KEY
            else:
                top.data[top.key] = value
                top.lines.append(top.key_mark.line)
                top.key = _NO_KEY

    def _open(self, ev, sequence: bool, top: _Frame | None) -> _Frame:
        """The frame of a collection whose start event came, inside `top` (None: the root)."""
        if ev.anchor is not None:
            self._check_anchor(ev.anchor, ev.start_mark)
            self.open_anchors[ev.anchor] = ev.start_mark
        kind = _SEQ_FRAME if sequence else _MAP_FRAME
        tag = ev.tag if ev.tag not in (None, "!") else None
        if tag is not None:
            _check_collection_tag(tag, kind, ev.start_mark)
        if top is None:
            where = None
        elif top.kind == _SEQ_FRAME:
            where = len(top.data)
        else:
            where = top.key
        frame = _Frame(kind, [] if kind == _SEQ_FRAME else {}, ev.anchor, tag, ev.start_mark, where)
        if tag in (_OMAP, _PAIRS):
            frame.kinds = []
        return frame

    @staticmethod
    def _key(top: _Frame, value: Any, mark, merge_mark: Any) -> None:
        """`value` as the next key of mapping `top`: a scalar, not one it has (or a merge key)."""
        if value is _MERGE_KEY:
            top.key = _MERGE_KEY
            top.key_mark = merge_mark
            return
        try:
            present = value in top.data
        except TypeError:
            raise YAMLLimitError("a mapping key must be a scalar", mark) from None
        if present:
            first = list(top.data).index(value)
            raise YAMLLimitError(f"duplicate key {token(value)} (first on line "
                                 f"{top.lines[first] + 1})", mark)
        top.key = value
        top.key_mark = mark

    def _check_anchor(self, name: str, mark) -> None:
        first = self.anchors.get(name)
        first_mark = first[2] if first is not None else self.open_anchors.get(name)
        if first_mark is not None:
            raise yaml.composer.ComposerError("found duplicate anchor; first occurrence", first_mark,
                                              "second occurrence", mark)

    def _anchor(self, name: str, value: Any, collection: bool, mark) -> None:
        self._check_anchor(name, mark)
        self.anchors[name] = (value, collection, mark)

    def _alias(self, ev) -> tuple[Any, bool, Any]:
        if ev.anchor in self.open_anchors:
            raise YAMLLimitError("recursive alias", ev.start_mark)
        hit = self.anchors.get(ev.anchor)
        if hit is None:
            raise yaml.composer.ComposerError(None, None, "found undefined alias", ev.start_mark)
        value, collection, anchor_mark = hit
        if value is _MERGE_KEY:         # an error where the safe loader gives it: at the anchor
            return value, False, anchor_mark
        if collection:
            self.aliases += 1
            if self.aliases > MAX_ALIASES:
                raise YAMLLimitError(f"more than {MAX_ALIASES} alias references", ev.start_mark)
        return value, collection, ev.start_mark

    def _finish(self, frame: _Frame, stack: list[_Frame]) -> Any:
        """The Python value of a collection whose end event came."""
        data = frame.data
        if frame.kind == _SEQ_FRAME:
            if frame.kinds is not None:             # !!omap, !!pairs: [(key, value), ...]
                what = "an ordered map" if frame.tag == _OMAP else "pairs"
                out = []
                for (item, mark) in frame.kinds:
                    if not isinstance(item, dict):
                        raise yaml.constructor.ConstructorError(
                            f"while constructing {what}", frame.mark,
                            f"expected a mapping of length 1, but found "
                            f"{'sequence' if isinstance(item, list) else 'scalar'}", mark)
                    if len(item) != 1:
                        raise yaml.constructor.ConstructorError(
                            f"while constructing {what}", frame.mark,
                            f"expected a single mapping item, but found {len(item)} items", mark)
                    out.append(next(iter(item.items())))
                return out
            return data
        if frame.key is not _NO_KEY:                # cannot happen: the parser pairs them
            raise YAMLLimitError("a mapping key without a value", frame.mark)
        if frame.merges:
            data = self._merged(frame)
        if frame.tag == _SET:
            return set(data)
        if self.make is not None:
            return self.make(tuple(f.where for f in stack[1:]) + ((frame.where,) if stack else ()),
                             data)
        return data

    def _merged(self, frame: _Frame) -> dict:
        """The mapping with its merge keys' mappings under its own entries, as the safe loader
        merges them: the own entries win, then the first of a list of mappings (PyYAML 6)."""
        sources: list[dict] = []
        for value, collection, mark in frame.merges.values():
            items = value if isinstance(value, list) and collection else [value]
            for item in reversed(items):
                if isinstance(item, set):
                    item = dict.fromkeys(item)
                if not isinstance(item, dict):
                    found = "sequence" if isinstance(item, list) else "scalar"
                    raise yaml.constructor.ConstructorError(
                        "while constructing a mapping", frame.mark,
                        f"expected a mapping {'' if items is value else 'or list of mappings '}"
                        f"for merging, but found {found}", mark)
                sources.append(item)
        out: dict = {}
        for item in sources:
            self.merged += len(item)
            if self.merged > MAX_MERGED:
                raise YAMLLimitError(f"merge keys copy more than {MAX_MERGED} entries", frame.mark)
            out.update(item)                        # a later source wins, as the safe loader's
        out.update(frame.data)
        return out


def _check_collection_tag(tag: str, kind: int, mark) -> None:
    """The safe loader's error for a collection of a tag it cannot build."""
    found = "sequence" if kind == _SEQ_FRAME else "mapping"
    problem = None
    if tag in _SCALAR_TAGS:
        problem = f"expected a scalar node, but found {found}"
    elif tag in (_MAP, _SET):
        if kind == _SEQ_FRAME:
            problem = "expected a mapping node, but found sequence"
    elif tag == _SEQ:
        if kind == _MAP_FRAME:
            problem = "expected a sequence node, but found mapping"
    elif tag in (_OMAP, _PAIRS):
        if kind == _MAP_FRAME:
            problem = "expected a sequence, but found mapping"
    else:
        problem = f"could not determine a constructor for the tag {tag!r}"
    if problem is not None:
        raise yaml.constructor.ConstructorError(None, None, problem, mark)
