"""The model file: versioned, human-readable YAML; `load(save(m)) == m`.

Reading checks every field first (`schema.check`, the one validator) and then builds the
model; writing loads the text back before it writes (`checked_dumps`), so a file that
`load` would refuse is never written.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Iterator

import yaml

from ..errors import InputError, ModelError
from ..files import atomic_write, check_utf8, load_yaml, read_bytes, token
from .graph import Edge, Group, Node, Table, TCGModel, to_dict
from .schema import FORMAT, EdgeRow, check, split_key

# libyaml's C dumper when present: same output, several times faster (loading: tcg_bt.files).
_Dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


class _PlainDumper(_Dumper):
    """Never writes anchors and aliases (shared objects are written out each time), so a model
    that is saved always loads back within the loader's alias budget (`tcg_bt.files`)."""

    def ignore_aliases(self, data) -> bool:
        return True



def _perception_from_dict(d: dict) -> Any:
    if d.get("perception") is None:
        return None
    from ..perception import PerceptionModel
    try:
        perception = PerceptionModel.from_dict(d["perception"])
    except ValueError as exc:
        where, reason = exc.args
        raise ModelError(reason, field=where) from None
    _check_perception_names(perception, d)
    return perception


def _check_perception_names(perception: Any, d: dict) -> None:
    """The perception model names the model's transitions and nodes, each entry once (as
    the kept statistics must: `tcg_bt.statistics.check_statistics`); an onset window of an
    unknown action or a label no transition has was loaded and never used, a second
    entry for one action silently replaced the first."""
    transitions, nodes = set(d["transitions"]), d["nodes"]
    for label, p in perception.labels.items():
        w = f"perception.labels.{label}"
        if label not in transitions:
            raise ModelError(f"{token(label)} is not a transition of the model", field=w)
        seen: set[str] = set()
        for i, (action, *_rest) in enumerate(p.onsets):
            if action not in nodes:
                raise ModelError(f"unknown node {token(action)}", field=f"{w}.onsets[{i}]")
            if action in seen:
                raise ModelError(f"the onsets of {token(action)} are listed twice", field=f"{w}.onsets[{i}]")
            seen.add(action)
    seen = set()
    for i, (action, *_rest) in enumerate(perception.turns):
        if action not in nodes:
            raise ModelError(f"unknown node {token(action)}", field=f"perception.turns[{i}]")
        if action in seen:
            raise ModelError(f"the turns of {token(action)} are listed twice", field=f"perception.turns[{i}]")
        seen.add(action)


def save(model: TCGModel, path: str | Path) -> None:
    """Write the model atomically (`tcg_bt.files.atomic_write`): the path holds the old file or
    the complete new one, whatever happens and however many writers; an OS error is an `InputError`.

    The text is loaded back first: a model that `load` would refuse is never written (a
    `ModelError` naming the path and the field instead)."""
    atomic_write(path, checked_dumps(model, str(path)), "model")


def checked_dumps(model: TCGModel, where: str = "<model>") -> str:
    """`dumps`, loaded back first: a `ModelError` naming `where` and the field if `load`
    would refuse the text (`save`, and `tcg-bt learn` printing the model)."""
    if not isinstance(model, TCGModel):
        raise TypeError(f"expected a TCGModel, got {type(model).__name__}")
    text = dumps(model)
    try:
        loads(text, where)
    except ModelError as exc:
        raise ModelError(f"not written, it would not load: {exc.reason}", where, exc.line,
                         exc.field) from None
    return text


def dumps(model: TCGModel) -> str:
    """The model file's text. A name that is not UTF-8 (a file name read with Python's
    surrogate escapes, such as b'x\\xff.txt') is written with backslash escapes ('x\\xff.txt')."""
    d = to_dict(model)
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


def from_dict(d: Any, source: str = "<model>", consume: bool = False) -> TCGModel:
    """The model of its file's data, checked (`schema.check`). `consume`: the data is the
    caller's no more and is emptied as the model is built (`load`: the two are never whole
    at once)."""
    try:
        return _from_dict(d, consume)
    except ModelError as exc:
        raise ModelError(exc.reason, source, exc.line, exc.field) from None


def _from_dict(d: Any, consume: bool = False) -> TCGModel:
    if not isinstance(d, dict):
        raise ModelError("not a tcg-bt model (expected a mapping)")
    fmt = d.get("format")
    if fmt != FORMAT:
        shown = token(fmt) if isinstance(fmt, str) else type(fmt).__name__
        raise ModelError(f"unsupported model format {shown}, expected {FORMAT!r}", field="format")
    check(d, _check_statistics)
    # checked: built as read, numbers that are times as floats
    nodes = {label: Node(label, float(nd["duration"]), float(nd["timeout"]), nd["count"],
                         nd["terminal"], nd["start"], nd["waits"], nd["group"])
             for label, nd in d["nodes"].items()}
    edges = [Edge(ed["origin"], ed["destination"], ed["trigger"], float(ed["wait"]), ed["count"])
             for ed in d["edges"]]
    if consume:
        d["edges"] = None
    parts: dict[str, str] = {}      # a context key's values, one object each (big tables)
    groups = []
    for i, gd in enumerate(d["groups"]):
        tables = []
        for j, td in enumerate(gd["tables"]):
            tf = tuple(td["features"])
            where = f"groups[{i}].tables[{j}].counts"
            counts = {}
            for k, c in td["counts"].items():
                key = tuple(parts.setdefault(p, p) for p in split_key(str(k), len(tf), where))
                # read-only, so equal count mappings are one object (`load` shares them)
                counts[key] = c if all(a.__class__ is str for a in c) else \
                    {str(a): n for a, n in c.items()}
            if consume:
                td["counts"] = None
            tables.append(Table(tf, counts, _factor_maps(td["factors"]) if "factors" in td else None))
        groups.append(Group(tuple(gd["members"]), tuple(gd["features"]), _factor_maps(gd["factors"]),
                            tables, int(gd.get("ambiguous", 0)), tuple(gd.get("comparisons") or []),
                            dict(gd.get("selection") or {})))
    return TCGModel(nodes=nodes, edges=edges, groups=groups, transitions=tuple(d["transitions"]),
                    tolerance=float(d["tolerance"]), relations=d["relations"],
                    fallback=d.get("fallback"), max_wait=float(d["max_wait"]),
                    summary=dict(d.get("summary") or {}), statistics=d.get("statistics"),
                    perception=_perception_from_dict(d))


def _factor_maps(d: dict) -> dict[str, dict[str, str]]:
    return {str(f): {str(k): str(v) for k, v in m.items()} for f, m in d.items()}


def _check_statistics(d: Any) -> None:
    """Kept statistics, checked as strictly as the model (`tcg_bt.statistics.check_statistics`):
    a model whose block `tcg-bt learn --update` could not merge and fit does not load."""
    from ..statistics import check_statistics
    check_statistics(d)


def load(path: str | Path) -> TCGModel:
    """Read a model file; a wrong version or a corrupt file gives a `ModelError` naming it.

    Through `tcg_bt.files`: a regular UTF-8 file, YAML with limits (aliases, duplicate keys,
    digits), then every field checked (`schema.check`).
    """
    path = str(path)
    try:
        data = read_bytes(path, "model")
        check_utf8(data, path)      # else the offset and the line; libyaml reads the bytes
    except ModelError:
        raise
    except InputError as exc:
        raise ModelError(exc.reason, exc.path, exc.line, exc.field) from None
    parsed = _parsed(data, path, "corrupt model file")
    del data                        # the file's bytes, the data and the model: two at a time
    return from_dict(parsed, path, consume=True)


def loads(text: str, source: str = "<string>") -> TCGModel:
    return from_dict(_parsed(text, source, "corrupt model"), source)


def _parsed(text: str | bytes, where: str, prefix: str) -> Any:
    """The model file's data; equal count mappings of the tables are one object (a big
    model's tables repeat a few small ones thousands of times)."""
    return load_yaml(text, where, prefix, ModelError, make=_Compact())


class _Compact:
    """What `load` makes of a model file's mappings as they are read, so that a big model's
    data takes about thrice its file's size, not ten times: a table's counts for one context
    are one object with any equal one (read-only, as the whole model), an edge keeps its
    five fields in slots (`schema.EdgeRow`)."""

    def __init__(self) -> None:
        self.counts: dict[tuple, dict] = {}

    def __call__(self, path: tuple, mapping: dict) -> Any:
        n = len(path)
        if n == 2 and path[0] == "edges" and len(mapping) == len(EdgeRow.__slots__) \
                and all(k in mapping for k in EdgeRow.__slots__):
            return EdgeRow(mapping)
        if n == 6 and path[0] == "groups" and path[2] == "tables" and path[4] == "counts":
            try:
                return self.counts.setdefault(tuple(mapping.items()), mapping)
            except TypeError:       # a value that is not a scalar: the check will say
                pass
        return mapping
