"""The model file: versioned, human-readable YAML; `load(save(m)) == m`.

Reading checks every field first (`schema.check`, the one validator) and then builds the
model; writing loads the text back before it writes (`checked_dumps`), so a file that
`load` would refuse is never written.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Iterator

from ..errors import InputError, ModelError
from ..files import CheckedReader, atomic_write
from ..limits import token
from ..yaml_reading import load_yaml
from ..yaml_writing import dump_yaml
from .graph import Edge, Group, Node, Table, TCGModel, to_dict
from .schema import FORMAT, EdgeRow, check, split_key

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
    the kept statistics must: `tcg_bt.model.statistics_schema.check_statistics`); an onset window of an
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
    return dump_yaml(to_dict(model))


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
                         nd["terminal"], nd["start"], nd["waits"], nd["group"],
                         {str(t): float(w) for t, w in (nd.get("decides") or {}).items()})
             for label, nd in d["nodes"].items()}
    # consumed: each row is replaced by its edge, one at a time (the memory of one is the next's)
    edges = d["edges"] if consume else list(d["edges"])
    for i, ed in enumerate(edges):
        edges[i] = Edge(ed["origin"], ed["destination"], ed["trigger"], float(ed["wait"]), ed["count"])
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
            rows = td["counts"]
            if consume:         # each key's text is freed as its tuple is made (a big table)
                td["counts"] = None
                keys: list = list(rows)
                pairs = ((k, rows.pop(k)) for k in _taken(keys))
            else:
                pairs = rows.items()
            for k, c in pairs:
                key = tuple(parts.setdefault(p, p) for p in split_key(str(k), len(tf), where))
                # read-only, so equal count mappings are one object (`load` shares them)
                counts[key] = c if all(a.__class__ is str for a in c) else \
                    {str(a): n for a, n in c.items()}
            del rows
            tables.append(Table(tf, counts, _factor_maps(td["factors"]) if "factors" in td else None))
        groups.append(Group(tuple(gd["members"]), tuple(gd["features"]), _factor_maps(gd["factors"]),
                            tables, int(gd.get("ambiguous", 0)), tuple(gd.get("comparisons") or []),
                            dict(gd.get("selection") or {})))
    return TCGModel(nodes=nodes, edges=edges, groups=groups, transitions=tuple(d["transitions"]),
                    tolerance=float(d["tolerance"]), relations=d["relations"],
                    fallback=d.get("fallback"), max_wait=float(d["max_wait"]),
                    summary=dict(d.get("summary") or {}), statistics=d.get("statistics"),
                    perception=_perception_from_dict(d))


def _taken(items: list) -> Iterator:
    """The items of a list in order, each taken out of it as it is given (the list ends empty
    of references, so what only it held is freed one item at a time)."""
    for i, item in enumerate(items):
        items[i] = None
        yield item
        del item


def _factor_maps(d: dict) -> dict[str, dict[str, str]]:
    return {str(f): {str(k): str(v) for k, v in m.items()} for f, m in d.items()}


def _check_statistics(d: Any) -> None:
    """Kept statistics, checked as strictly as the model (`statistics_schema.check_statistics`):
    a model whose block `tcg-bt learn --update` could not merge and fit does not load."""
    from .statistics_schema import check_statistics
    check_statistics(d)


def load(path: str | Path) -> TCGModel:
    """Read a model file; a wrong version or a corrupt file gives a `ModelError` naming it.

    Through `tcg_bt.files` and `tcg_bt.yaml_reading`: a regular UTF-8 file, YAML with limits (aliases, duplicate keys,
    digits), then every field checked (`schema.check`).
    """
    path = str(path)
    try:
        source = CheckedReader(path, "model")
    except ModelError:
        raise
    except InputError as exc:
        raise ModelError(exc.reason, exc.path, exc.line, exc.field) from None
    try:        # read piece by piece as parsed: the file's bytes are never held whole
        parsed = _parsed(source, path, "corrupt model file")
    finally:
        source.close()
    return from_dict(parsed, path, consume=True)


def loads(text: str, source: str = "<string>") -> TCGModel:
    return from_dict(_parsed(text, source, "corrupt model"), source)


def _parsed(text: str | CheckedReader, where: str, prefix: str) -> Any:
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
