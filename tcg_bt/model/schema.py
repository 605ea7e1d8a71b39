"""The model file's schema: every field's type and value, checked before anything is built.

Why: a model file is input like any other. A field of the wrong type, a zero or
negative count, a negative duration or tolerance, an unknown `relations` value
or a reserved name would load and then fail (or silently decide wrongly) later,
far from the file. `check` refuses them at load time with a `ModelError` naming the
field, in three passes, each assuming the one before: `check_model` (every field's type
and range), `check_references` (names that must refer to something, context keys) and
`check_consistency` (fields that must agree with each other). `model.from_dict` runs it,
then builds the model without checking anything more.
"""
from __future__ import annotations

import re
from typing import Any

from ..context import END, FEATURES, TIMEOUT
from ..intervals import COMPARISONS
from ..errors import ModelError
from ..limits import MAX_INT_DIGITS, MAX_SECONDS, integer, number, token

FORMAT = "tcg-bt/1"                     # the model file's version
RELATIONS = ("allen", "point")
START = "START"
RESERVED_ACTIONS = (END, START)         # the model's own markers: no robot action may be named so
RESERVED_TRANSITIONS = (TIMEOUT,)       # the trigger of a timeout: no transition may be named so
MAX_DURATION = 2 * MAX_SECONDS          # a difference of two demonstration times
# Robot actions in one demonstration, and so `summary.longest`: the selector ends a session
# after 2 x longest + 2 actions (`PolicySelector.max_actions`), so a session of any model
# that loads takes at most 2 x MAX_ACTIONS + 2 actions, whatever its file says.
MAX_ACTIONS = 10_000
SEP = "|"                               # joins a context key's values (`split_key`)
_SCALARS = (str, int, float)
_OCCURRENCE = re.compile(r"[1-9][0-9]{0,5}")


class EdgeRow:
    """An edge's mapping as `load` reads it, its five fields in slots (a dict of five takes
    thrice the memory), checked and read as the mapping would be."""

    __slots__ = ("origin", "destination", "trigger", "wait", "count")

    def __init__(self, mapping: dict) -> None:
        for k in self.__slots__:
            setattr(self, k, mapping[k])

    def __getitem__(self, key: str) -> Any:
        try:
            return getattr(self, key)
        except (AttributeError, TypeError):
            raise KeyError(key) from None

    def __contains__(self, key: object) -> bool:
        return key in self.__slots__

    def get(self, key: str, default: Any = None) -> Any:
        return getattr(self, key) if key in self.__slots__ else default


_MAPPINGS = (dict, EdgeRow)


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


def check(d: dict, statistics: Any = None) -> None:
    """The model file's one validator: raise `ModelError(field=...)` on the first thing wrong in
    `d` (a model's raw data), in the order `check_model`, `check_references`, the kept
    statistics (`statistics(d["statistics"])` when given and present), `check_consistency`."""
    check_model(d)
    check_references(d)
    if statistics is not None and d.get("statistics") is not None:
        statistics(d["statistics"])
    check_consistency(d)


def split_key(s: str, n: int, where: str) -> tuple[str, ...]:
    """A table's context key (`n` values joined by `SEP`, ``()`` for none) as its values."""
    parts = tuple() if s == "()" else tuple(s.split(SEP))
    if len(parts) != n:
        raise ModelError(f"context key {s!r} has {len(parts)} parts, expected {n}", field=where)
    return parts


def check_model(d: dict) -> None:
    """Raise `ModelError(field=...)` on the first field of `d` (a model's raw data) that is
    wrong: the top-level fields, the summary, the nodes, the edges, the groups and their
    tables, in that order."""
    transitions = _check_top(d)
    summary = d.get("summary")
    if summary is not None:
        _check_summary(summary)
    nodes = _typed(d, "nodes", dict, "", "a mapping")
    for label, nd in nodes.items():
        _check_node(label, nd, transitions)
    for i, ed in enumerate(_typed(d, "edges", list, "", "list")):
        _check_edge(ed, transitions, f"edges[{i}].")
    for i, gd in enumerate(_typed(d, "groups", list, "", "list")):
        _check_group(gd, nodes, f"groups[{i}].")


def _check_top(d: dict) -> list[str]:
    """Tolerance, max_wait, relations, fallback and the transitions; the transitions."""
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
    return transitions


def _check_summary(summary: Any) -> None:
    _flat_map(summary, "summary")
    for key, lo in (("longest", 1), ("demonstrations", 0)):     # read by the policy, describe
        if key in summary:
            integer(summary[key], f"summary.{key}", lo, MAX_ACTIONS if key == "longest" else
                    10**MAX_INT_DIGITS - 1, error=ModelError)


def _check_node(label: Any, nd: Any, transitions: list[str]) -> None:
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
    decides = nd.get("decides")         # optional (files before it: decide at the window)
    if decides is not None:
        if not isinstance(decides, dict):
            raise ModelError(f"expected a mapping of transitions to seconds, got "
                             f"{type(decides).__name__}", field=f"{w}decides")
        for t in decides:
            if t not in transitions:
                raise ModelError(f"{token(t)} is not a transition", field=f"{w}decides")
            _num(decides, t, f"{w}decides.", 0.0, MAX_DURATION)


def _check_edge(ed: Any, transitions: list[str], w: str) -> None:
    if not isinstance(ed, _MAPPINGS):
        raise ModelError(f"expected a mapping, got {type(ed).__name__}", field=w[:-1])
    for key in ("origin", "destination", "trigger"):
        _typed(ed, key, str, w, "str")
    if ed["trigger"] != TIMEOUT and ed["trigger"] not in transitions:
        raise ModelError(f"trigger {token(ed['trigger'])} is neither a transition nor {TIMEOUT}",
                         field=f"{w}trigger")
    _num(ed, "wait", w, -MAX_DURATION, MAX_DURATION)
    _int(ed, "count", w, 1)


def _check_group(gd: Any, nodes: dict, w: str) -> None:
    """A group's members, features, selection and factors, then each of its tables."""
    if not isinstance(gd, dict):
        raise ModelError(f"expected a mapping, got {type(gd).__name__}", field=w[:-1])
    for m in _labels(_typed(gd, "members", list, w, "list"), f"{w}members"):
        if m not in nodes:
            raise ModelError(f"unknown node {token(m)}", field=f"{w}members")
    _features(_typed(gd, "features", list, w, "list"), f"{w}features")
    _int(gd, "ambiguous", w, 0, default=0)
    if gd.get("comparisons") is not None:
        _labels(gd["comparisons"], f"{w}comparisons")       # check_references: the names
    if gd.get("selection") is not None:
        _flat_map(gd["selection"], f"{w}selection")
    factors = _typed(gd, "factors", dict, w, "a mapping")
    _factor_maps(factors, f"{w}factors")
    for j, td in enumerate(_typed(gd, "tables", list, w, "list")):
        _check_table(td, factors, f"{w}tables[{j}].")


def _factor_maps(factors: dict, fld: str) -> None:
    """A feature -> {value: factor id} mapping of a group or of a back-off table."""
    for f, m in factors.items():
        if f not in FEATURES:
            raise ModelError(f"unknown context feature {token(f)}", field=fld)
        _scalar_map(m, f"{fld}.{f}")


def _check_table(td: Any, factors: dict, tw: str) -> None:
    """A table's features (each with factors, its own or the group's) and its counts."""
    if not isinstance(td, dict):
        raise ModelError(f"expected a mapping, got {type(td).__name__}", field=tw[:-1])
    _features(_typed(td, "features", list, tw, "list"), f"{tw}features")
    own = {}
    if "factors" in td:                                  # a back-off table's own factors
        own = _typed(td, "factors", dict, tw, "a mapping")
        _factor_maps(own, f"{tw}factors")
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


def check_references(d: dict) -> None:
    """Raise `ModelError(field=...)` where a field of `d` (each of them of the right type, as
    `check_model` checks) names what is not there: an edge's node, a table's action, an
    end-point comparison, a node's group, the fallback; or a context key has the wrong number
    of values, a group no table, a table's own factors miss one of its features, or a
    selection value is not a scalar."""
    nodes = d["nodes"]
    if not nodes:
        raise ModelError("model has no nodes", field="nodes")
    for i, ed in enumerate(d["edges"]):
        for end in ("origin", "destination"):
            if ed[end] not in nodes:
                raise ModelError(f"unknown node {ed[end]!r}", field=f"edges[{i}].{end}")
    for i, gd in enumerate(d["groups"]):
        w = f"groups[{i}]."
        for j, td in enumerate(gd["tables"]):
            tw = f"{w}tables[{j}]."
            for k, c in td["counts"].items():
                for a in c:
                    if a != END and a not in nodes:
                        raise ModelError(f"unknown action {a!r}", field=f"{tw}counts.{k}")
                split_key(str(k), len(td["features"]), f"{tw}counts")
            if "factors" in td:
                for f in td["features"]:
                    if f not in td["factors"]:
                        raise ModelError(f"no factors for feature {f!r}", field=f"{tw}factors")
        if not gd["tables"]:
            raise ModelError("group has no tables", field=f"{w}tables")
        comparisons = gd.get("comparisons") or []
        if not isinstance(comparisons, list):
            raise ModelError("expected a list", field=f"{w}comparisons")
        for c in comparisons:
            if not isinstance(c, str) or c not in COMPARISONS:
                raise ModelError(f"unknown end-point comparison {c!r}"[:80], field=f"{w}comparisons")
        selection = gd.get("selection") or {}
        if not isinstance(selection, dict) or not all(
                isinstance(k, str) and (v is None or isinstance(v, (str, int, float)))
                for k, v in selection.items()):
            raise ModelError("expected a mapping of names to values", field=f"{w}selection")
    for label, nd in nodes.items():
        if not 0 <= nd["group"] < len(d["groups"]):
            raise ModelError(f"group {nd['group']} does not exist", field=f"nodes.{label}.group")
    fallback = d.get("fallback")
    if fallback is not None and fallback not in nodes:
        raise ModelError(f"fallback {fallback!r} is not a node", field="fallback")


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


def check_consistency(d: dict) -> None:
    """Raise `ModelError(field=...)` where the fields of a model (each of them valid, as
    `check_model` and `check_references` check) disagree with each other, as no learned
    model does: the groups partition the nodes and each node's `group` is its group's
    index; some node starts and some node ends a session, and every node reaches a
    terminal node through the edges (no cycle without end); a node's count is its edges'
    counts plus its endings; starts = endings = `summary.demonstrations`; each group's
    tables use its features, count as many decisions as its members occurred, and use
    every factor id of their maps and no other; K values are occurrence numbers
    1 .. `MAX_ACTIONS`; the kept statistics, if any, agree with the summary."""
    nodes, groups, edges = d["nodes"], d["groups"], d["edges"]
    summary = d.get("summary") or {}
    _check_membership(nodes, groups)
    _check_starts_and_endings(nodes, summary)
    _check_edge_counts(nodes, edges)
    _check_every_node_ends(nodes, edges)
    for i, gd in enumerate(groups):
        _check_tables(gd, nodes, f"groups[{i}].")
    stats = d.get("statistics")
    if isinstance(stats, dict):
        for key in ("longest", "demonstrations"):
            if key in summary and key in stats and summary[key] != stats[key]:
                raise ModelError(f"counts disagree: summary {summary[key]}, statistics "
                                 f"{token(stats[key])}", field=f"summary.{key}")


def _check_membership(nodes: dict, groups: list) -> None:
    """The groups partition the nodes, and each node's `group` is its group's index."""
    owner: dict[str, int] = {}
    for i, gd in enumerate(groups):
        if not gd["members"]:
            raise ModelError("a group without members", field=f"groups[{i}].members")
        for m in gd["members"]:
            if m in owner:
                raise ModelError(f"node {token(m)} is a member of groups[{owner[m]}] and of "
                                 f"groups[{i}]", field=f"groups[{i}].members")
            owner[m] = i
    for label, nd in nodes.items():
        if label not in owner:
            raise ModelError(f"the node is a member of no group (its group says {nd['group']})",
                             field=f"nodes.{label}.group")
        if nd["group"] != owner[label]:
            raise ModelError(f"group {nd['group']}, but the node is a member of "
                             f"groups[{owner[label]}]", field=f"nodes.{label}.group")


def _check_starts_and_endings(nodes: dict, summary: dict) -> None:
    """Some node starts and some node ends a session; starts = endings = demonstrations."""
    starts = sum(nd["start"] for nd in nodes.values())
    ends = sum(nd["terminal"] for nd in nodes.values())
    if not starts:
        raise ModelError("no start node (every node has start 0): a session could not begin",
                         field="nodes")
    if not ends:
        raise ModelError("no terminal node (every node has terminal 0): a session could never "
                         "end", field="nodes")
    if starts != ends:
        raise ModelError(f"counts disagree: the nodes' starts add up to {starts}, their endings "
                         f"to {ends}", field="nodes")
    if "demonstrations" in summary and summary["demonstrations"] != starts:
        raise ModelError(f"counts disagree: {summary['demonstrations']} demonstrations, the "
                         f"nodes' starts add up to {starts}", field="summary.demonstrations")


def _check_edge_counts(nodes: dict, edges: list) -> None:
    """Each edge once; a node's count is its edges' counts plus its endings."""
    out = dict.fromkeys(nodes, 0)
    _check_distinct_edges(edges)
    for ed in edges:
        out[ed["origin"]] += ed["count"]
    for label, nd in nodes.items():
        if out[label] + nd["terminal"] != nd["count"]:
            raise ModelError(f"counts disagree: the edges from {label} count {out[label]} and it "
                             f"ended {nd['terminal']} demonstrations, so count should be "
                             f"{out[label] + nd['terminal']}, got {nd['count']}",
                             field=f"nodes.{label}.count")


def _check_every_node_ends(nodes: dict, edges: list) -> None:
    """Every node reaches a terminal node through the edges (no cycle without end)."""
    into: dict[str, list[str]] = {}     # lists, not sets: a big model's edges, 8 bytes each
    for ed in edges:
        into.setdefault(ed["destination"], []).append(ed["origin"])
    reach = [label for label, nd in nodes.items() if nd["terminal"]]
    ending = set(reach)
    while reach:
        for o in into.get(reach.pop(), ()):
            if o not in ending:
                ending.add(o)
                reach.append(o)
    for label in nodes:
        if label not in ending:
            raise ModelError("no path from this node to a terminal node: a session that gets "
                             "here could never end", field=f"nodes.{label}")


def _check_distinct_edges(edges: list) -> None:
    """No two edges with one origin, destination and trigger (the first such edge named):
    compared origin by origin, so a big model's edges are never all keyed at once."""
    by_origin: dict[str, list[int]] = {}
    for i, ed in enumerate(edges):
        by_origin.setdefault(ed["origin"], []).append(i)
    first: tuple[int, int] | None = None            # (the duplicate, the edge it repeats)
    for indexes in by_origin.values():
        seen: dict[tuple[str, str], int] = {}
        for i in indexes:
            key = (edges[i]["destination"], edges[i]["trigger"])
            j = seen.setdefault(key, i)
            if j != i:
                if first is None or i < first[0]:
                    first = (i, j)
                break
    if first is not None:
        i, j = first
        ed = edges[i]
        raise ModelError(f"edge {ed['origin']} -> {ed['destination']} on {ed['trigger']} is also "
                         f"edges[{j}]", field=f"edges[{i}]")


def _check_tables(gd: dict, nodes: dict, w: str) -> None:
    feats = gd["features"]
    factors = gd["factors"]
    for f in factors:
        if f not in feats:
            raise ModelError(f"factors of {f!r}, a feature the group does not use",
                             field=f"{w}factors.{f}")
    if "K" in factors:
        _check_occurrences(factors["K"], f"{w}factors.K")
    decisions = sum(nodes[m]["count"] for m in gd["members"])
    for j, td in enumerate(gd["tables"]):
        tw = f"{w}tables[{j}]."
        if j == 0 and list(td["features"]) != list(feats):
            raise ModelError(f"the first table's features are {'+'.join(td['features']) or '(none)'}, "
                             f"the group's {'+'.join(feats) or '(none)'}", field=f"{tw}features")
        own = td.get("factors")
        if own is not None and "K" in own:
            _check_occurrences(own["K"], f"{tw}factors.K")
        total = 0
        used: list[set[str]] = [set() for _ in td["features"]]
        for k, c in td["counts"].items():
            total += sum(c.values())
            parts = () if str(k) == "()" else tuple(str(k).split("|"))
            for p, part in enumerate(parts[:len(used)]):
                used[p].add(part)
        if total != decisions:
            raise ModelError(f"counts disagree: the table counts {total} decisions, the group's "
                             f"members occurred {decisions} times", field=f"{tw}counts")
        for p, f in enumerate(td["features"]):
            where = f"{tw}factors.{f}" if own is not None and f in own else f"{w}factors.{f}"
            ids = {str(v) for v in (own if own is not None and f in own else factors)[f].values()}
            unused = sorted(ids - used[p])
            if unused:
                raise ModelError(f"factor id(s) {', '.join(map(token, unused[:3]))} of {f} that no "
                                 f"context of {tw[:-1]} uses", field=where)
            unknown = sorted(used[p] - ids)
            if unknown:
                raise ModelError(f"context value {token(unknown[0])} of {f} is no factor id of "
                                 f"{where}", field=f"{tw}counts")


def _check_occurrences(kmap: dict, fld: str) -> None:
    for k in kmap:
        text = str(k)
        if isinstance(k, bool) or not _OCCURRENCE.fullmatch(text) or int(text) > MAX_ACTIONS:
            raise ModelError(f"K values are occurrence numbers 1 to {MAX_ACTIONS}, got {token(k)}",
                             field=fld)
