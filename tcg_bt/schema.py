"""The model file's schema: every field's type and value, checked before anything is built.

Why: a model file is input like any other. A field of the wrong type, a zero or
negative count, a negative duration or tolerance, an unknown `relations` value
or a reserved name would load and then fail (or silently decide wrongly) later,
far from the file. `check_model` refuses them at load time with a `ModelError`
naming the field. `model.from_dict` calls it first; fields this schema does not
know are left to `from_dict` (so optional fields can be added there freely).
"""
from __future__ import annotations

from typing import Any

from .context import END, FEATURES, TIMEOUT
from .errors import ModelError
from .files import MAX_INT_DIGITS, MAX_SECONDS, integer, number, token

RELATIONS = ("allen", "point")
START = "START"
RESERVED_ACTIONS = (END, START)         # the model's own markers: no robot action may be named so
RESERVED_TRANSITIONS = (TIMEOUT,)       # the trigger of a timeout: no transition may be named so
MAX_DURATION = 2 * MAX_SECONDS          # a difference of two demonstration times
_SCALARS = (str, int, float)


def _num(d: dict, key: str, where: str, lo: float, hi: float) -> float:
    if key not in d:
        raise ModelError("missing field", field=f"{where}{key}")
    return number(d[key], f"{where}{key}", lo, hi, error=ModelError)


def _int(d: dict, key: str, where: str, lo: int = 0, hi: int | None = None, default=None) -> int:
    if key not in d:
        if default is not None:
            return default
        raise ModelError("missing field", field=f"{where}{key}")
    if hi is None:
        return integer(d[key], f"{where}{key}", lo, error=ModelError)
    return integer(d[key], f"{where}{key}", lo, hi, error=ModelError)


def _typed(d: dict, key: str, kind, where: str, name: str):
    if key not in d:
        raise ModelError("missing field", field=f"{where}{key}")
    v = d[key]
    if not isinstance(v, kind) or (kind is not bool and isinstance(v, bool)):
        raise ModelError(f"expected {name}, got {type(v).__name__}", field=f"{where}{key}")
    return v


def _labels(v: Any, fld: str) -> list[str]:
    if not isinstance(v, list):
        raise ModelError(f"expected a list of labels, got {type(v).__name__}", field=fld)
    for i, x in enumerate(v):
        if not isinstance(x, str) or not x:
            raise ModelError(f"expected a non-empty label, got {type(x).__name__}", field=f"{fld}[{i}]")
    if len(set(v)) != len(v):
        raise ModelError("a label is listed twice", field=fld)
    return v


def _scalar_map(m: Any, fld: str) -> None:
    if not isinstance(m, dict):
        raise ModelError(f"expected a mapping, got {type(m).__name__}", field=fld)
    for k, v in m.items():
        for x in (k, v):
            if isinstance(x, bool) or not isinstance(x, _SCALARS):
                raise ModelError(f"keys and values must be labels or numbers, got {type(x).__name__}",
                                 field=f"{fld}.{k}" if isinstance(k, _SCALARS) else fld)


def check_model(d: dict) -> None:
    """Raise `ModelError(field=...)` on the first field of `d` (a model's raw data) that is wrong."""
    _num(d, "tolerance", "", 0.0, MAX_SECONDS)
    _num(d, "max_wait", "", 0.0, 2 * MAX_DURATION)   # learning: twice the longest response
    relations = _typed(d, "relations", str, "", "str")
    if relations not in RELATIONS:
        raise ModelError(f"unknown relations {token(relations)}, expected one of {', '.join(RELATIONS)}",
                         field="relations")
    fallback = d.get("fallback")
    if fallback is not None and not isinstance(fallback, str):
        raise ModelError(f"expected a label or null, got {type(fallback).__name__}", field="fallback")
    transitions = _labels(_typed(d, "transitions", list, "", "list"), "transitions")
    for t in transitions:
        if t in RESERVED_TRANSITIONS:
            raise ModelError(f"{t!r} is reserved (the trigger of a timeout) and cannot be a transition",
                             field="transitions")
    summary = d.get("summary")
    if summary is not None:
        _flat_map(summary, "summary")
        for key, lo in (("longest", 1), ("demonstrations", 0)):     # read by the policy, describe
            if key in summary:
                integer(summary[key], f"summary.{key}", lo, 10**6 if key == "longest" else
                        10**MAX_INT_DIGITS - 1, error=ModelError)
    nodes = _typed(d, "nodes", dict, "", "a mapping")
    for label, nd in nodes.items():
        if not isinstance(label, str) or not label:
            raise ModelError(f"a node label must be text, got {type(label).__name__}", field="nodes")
        w = f"nodes.{label}."
        if label in RESERVED_ACTIONS:
            raise ModelError(f"{label!r} is reserved (the model's own marker) and cannot be an action",
                             field=w[:-1])
        if label in transitions:
            raise ModelError(f"{label!r} is both an action and a transition", field=w[:-1])
        if not isinstance(nd, dict):
            raise ModelError(f"expected a mapping, got {type(nd).__name__}", field=w[:-1])
        _num(nd, "duration", w, 0.0, MAX_DURATION)
        _num(nd, "timeout", w, -MAX_DURATION, MAX_DURATION)
        count = _int(nd, "count", w, 1)
        _int(nd, "terminal", w, 0, count)
        _int(nd, "start", w, 0, count)
        _typed(nd, "waits", bool, w, "bool")
        _int(nd, "group", w, 0)
    edges = _typed(d, "edges", list, "", "list")
    for i, ed in enumerate(edges):
        w = f"edges[{i}]."
        if not isinstance(ed, dict):
            raise ModelError(f"expected a mapping, got {type(ed).__name__}", field=w[:-1])
        for key in ("origin", "destination", "trigger"):
            _typed(ed, key, str, w, "str")
        if ed["trigger"] != TIMEOUT and ed["trigger"] not in transitions:
            raise ModelError(f"trigger {token(ed['trigger'])} is neither a transition nor {TIMEOUT}",
                             field=f"{w}trigger")
        _num(ed, "wait", w, -MAX_DURATION, MAX_DURATION)
        _int(ed, "count", w, 1)
    groups = _typed(d, "groups", list, "", "list")
    for i, gd in enumerate(groups):
        w = f"groups[{i}]."
        if not isinstance(gd, dict):
            raise ModelError(f"expected a mapping, got {type(gd).__name__}", field=w[:-1])
        for m in _labels(_typed(gd, "members", list, w, "list"), f"{w}members"):
            if m not in nodes:
                raise ModelError(f"unknown node {token(m)}", field=f"{w}members")
        _features(_typed(gd, "features", list, w, "list"), f"{w}features")
        _int(gd, "ambiguous", w, 0, default=0)
        if gd.get("comparisons") is not None:
            _labels(gd["comparisons"], f"{w}comparisons")       # from_dict checks the names
        if gd.get("selection") is not None:
            _flat_map(gd["selection"], f"{w}selection")
        factors = _typed(gd, "factors", dict, w, "a mapping")
        for f, m in factors.items():
            if f not in FEATURES:
                raise ModelError(f"unknown context feature {token(f)}", field=f"{w}factors")
            _scalar_map(m, f"{w}factors.{f}")
        tables = _typed(gd, "tables", list, w, "list")
        for j, td in enumerate(tables):
            tw = f"{w}tables[{j}]."
            if not isinstance(td, dict):
                raise ModelError(f"expected a mapping, got {type(td).__name__}", field=tw[:-1])
            _features(_typed(td, "features", list, tw, "list"), f"{tw}features")
            own = {}
            if "factors" in td:                                  # a back-off table's own factors
                own = _typed(td, "factors", dict, tw, "a mapping")
                for f, m in own.items():
                    if f not in FEATURES:
                        raise ModelError(f"unknown context feature {token(f)}", field=f"{tw}factors")
                    _scalar_map(m, f"{tw}factors.{f}")
            for f in td["features"]:
                if f not in factors and f not in own:
                    raise ModelError(f"feature {f!r} has no factors", field=f"{tw}features")
            counts = _typed(td, "counts", dict, tw, "a mapping")
            for k, c in counts.items():
                if isinstance(k, bool) or not isinstance(k, _SCALARS):
                    raise ModelError(f"a context key must be text, got {type(k).__name__}",
                                     field=f"{tw}counts")
                if not isinstance(c, dict) or not all(isinstance(n, int) and not isinstance(n, bool)
                                                      for n in c.values()):
                    raise ModelError("counts must map actions to integers", field=f"{tw}counts.{k}")
                for a, n in c.items():
                    integer(n, f"{tw}counts.{k}.{a}", 1, error=ModelError)


def _flat_map(m: Any, fld: str) -> None:
    """A mapping of text to numbers, text, booleans, null or flat lists of them (summary,
    selection): printed and saved back, never nested (no deep structure reaches the dumper)."""
    if not isinstance(m, dict):
        raise ModelError(f"expected a mapping, got {type(m).__name__}", field=fld)
    for k, v in m.items():
        if not isinstance(k, str):
            raise ModelError(f"a key must be text, got {type(k).__name__}", field=fld)
        for x in (v if isinstance(v, list) else [v]):
            if x is None or isinstance(x, (str, bool)):
                continue
            if isinstance(x, int):
                integer(x, f"{fld}.{k}", -10**MAX_INT_DIGITS + 1, error=ModelError)
            elif isinstance(x, float):
                number(x, f"{fld}.{k}", -float("inf"), float("inf"), error=ModelError)
            else:
                raise ModelError("values must be numbers, text or lists of them", field=f"{fld}.{k}")


def _features(v: list, fld: str) -> None:
    for f in v:
        if not isinstance(f, str) or f not in FEATURES:
            raise ModelError(f"unknown context feature {token(f)}", field=fld)
    if len(set(v)) != len(v):
        raise ModelError("a feature is listed twice", field=fld)
