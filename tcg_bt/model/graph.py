"""The learned TCG as plain data: nodes, edges, role groups, factored n-gram tables.

Learning (`tcg_bt.learning.learn`) produces a `TCGModel`; everything that uses it
(policy selection, behaviour trees, the ROS node) only reads it. Two models are equal
when their files would be (`to_dict`); `describe` and `to_dot` print one.
"""
from __future__ import annotations

import functools
from dataclasses import asdict, dataclass, field, fields
from typing import Any, Iterator

from ..context import END, TIMEOUT
from ..intervals import COMPARISON_NAMES
from .schema import FORMAT, SEP


@dataclass(slots=True)
class Node:
    """{alpha, delta, omega_n, Omega}: an action, its mean duration, its timeout wait, terminal."""

    label: str
    duration: float          # delta: mean duration, each occurrence counted once
    timeout: float           # omega_n: mean wait after the action before a timeout transition
    count: int = 0           # occurrences in training
    terminal: int = 0        # demonstrations that ended with this action
    start: int = 0           # demonstrations that began with this action
    waits: bool = True       # the demonstrator waited for a response to end before acting
    group: int = 0           # role group (actions that are alternatives at one decision)
    # a node that acts during responses: per trigger, how long after its onset (or the
    # action's end, when later) the demonstrator decided; empty: at the listening window
    decides: dict[str, float] = field(default_factory=dict)

    @property
    def is_terminal(self) -> bool:
        return self.terminal > 0


@dataclass(slots=True)
class Edge:
    """{eta_o, eta_d, epsilon, omega_e}: origin, destination, trigger, wait after the trigger ends."""

    origin: str
    destination: str
    trigger: str
    wait: float
    count: int = 0


@dataclass
class Table:
    """n-gram counts: a context key (factor ids of `features`) -> next action -> count."""

    features: tuple[str, ...]
    counts: dict[tuple[str, ...], dict[str, int]]
    factors: dict[str, dict[str, str]] | None = None   # its own ITR factoring; None: the group's

    def factor_map(self, group: "Group", feature: str) -> dict[str, str]:
        return (self.factors if self.factors is not None else group.factors).get(feature, {})


@dataclass
class Group:
    """The decisions taken after the actions of one role group."""

    members: tuple[str, ...]
    features: tuple[str, ...]                 # the chosen context: the n-gram order is len + 1
    factors: dict[str, dict[str, str]]        # feature -> raw value -> factor id (ITR factoring)
    tables: list[Table]                       # tables[0] uses `features`; the rest are back-offs
    ambiguous: int = 0                        # training decisions the chosen context could not separate
    comparisons: tuple[str, ...] = ()         # the end-point comparisons that decide R (see intervals)
    selection: dict[str, Any] = field(default_factory=dict)  # how the context was chosen, and the runner-up

    @property
    def shares(self) -> bool:
        """Members share continuations and endings when the context does not name the node."""
        return "L" not in self.features and len(self.members) > 1


@dataclass
class TCGModel:
    nodes: dict[str, Node]
    edges: list[Edge]
    groups: list[Group]
    transitions: tuple[str, ...]
    tolerance: float = 0.05
    relations: str = "allen"                  # "allen" (13 relations) or "point" (baseline)
    fallback: str | None = None               # action chosen when nothing can be inferred
    max_wait: float = 10.0                    # longest wait for a response that never ends
    summary: dict[str, Any] = field(default_factory=dict)
    statistics: dict[str, Any] | None = None  # what it was counted from (`learning.statistics`), if kept
    perception: Any = None                    # tcg_bt.perception.PerceptionModel, or None (older files)

    # --- derived look-ups (not stored) ---------------------------------------------------
    def __post_init__(self) -> None:
        self._index()

    def _index(self) -> None:
        self.triggers: dict[str, set[str]] = {}
        for e in self.edges:
            self.triggers.setdefault(e.origin, set()).add(e.trigger)
        self._allowed: dict[tuple[str, str], dict[str, int]] = {}
        self._caches: dict[str, dict] = {}
        self.__dict__.pop("edge_counts", None)      # made again when first asked for
        self.__dict__.pop("trigger_wait", None)

    @functools.cached_property
    def edge_counts(self) -> dict[tuple[str, str], dict[str, int]]:
        """(origin, trigger) -> destination -> count; made when first asked for (acting asks,
        `tcg-bt show` of a big model never does)."""
        out: dict[tuple[str, str], dict[str, int]] = {}
        for e in self.edges:
            by = out.setdefault((e.origin, e.trigger), {})
            by[e.destination] = by.get(e.destination, 0) + e.count
        return out

    @functools.cached_property
    def trigger_wait(self) -> dict[tuple[str, str], float]:
        """(origin, trigger) -> the mean wait after the trigger, weighed by the edges' counts
        (summed in edge order); made when first asked for."""
        by_key: dict[tuple[str, str], list[Edge]] = {}
        for e in self.edges:
            by_key.setdefault((e.origin, e.trigger), []).append(e)
        return {k: sum(e.wait * e.count for e in v) / max(1, sum(e.count for e in v))
                for k, v in by_key.items()}

    def cache(self, name: str) -> dict:
        """A memo that lives as long as this model object (never copied, never saved)."""
        return self._caches.setdefault(name, {})

    def __getstate__(self) -> dict:
        # copies and pickles carry the data only; derived look-ups are rebuilt
        return {k: v for k, v in self.__dict__.items()
                if k in {f.name for f in fields(self)}}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._index()

    def allowed(self, label: str, trigger: str) -> dict[str, int]:
        """What the graph lets follow `label` after `trigger`, with the evidence (edge counts).

        The node's own edges for that trigger; where it has none, its role group's; where
        the group has none either, any of the node's (then the group's) destinations. A
        group whose context does not name the node shares all of its members' edges.
        END follows wherever a demonstration ended after the node (or, sharing, a member).
        """
        key = (label, trigger)
        hit = self._allowed.get(key)
        if hit is not None:
            return hit
        node = self.nodes[label]
        group = self.groups[node.group] if 0 <= node.group < len(self.groups) else None
        members = group.members if group is not None else (label,)
        out = allowed_destinations(label, trigger, members, group is not None and group.shares,
                                   self.edge_counts, self.triggers,
                                   {n: x.terminal for n, x in self.nodes.items()},
                                   mates(group, label) if group is not None else ())
        self._allowed[key] = out
        return out

    @property
    def actions(self) -> list[str]:
        return sorted(self.nodes)

    @property
    def start_node(self) -> str:
        return max(self.nodes.values(), key=lambda n: (n.start, n.count, n.label)).label

    def group_of(self, label: str) -> Group | None:
        node = self.nodes.get(label)
        return self.groups[node.group] if node is not None else None

    def __eq__(self, other: object) -> bool:
        return isinstance(other, TCGModel) and to_dict(self) == to_dict(other)

    def describe(self) -> str:
        """Nodes and edges, readably (`tcg-bt show`)."""
        return "\n".join(self.describe_lines())

    def describe_lines(self) -> Iterator[str]:
        """`describe`'s lines one at a time: `tcg-bt show` of a big model prints them as they
        come, never the whole text at once."""
        yield from [f"TCG model ({self.summary.get('demonstrations', '?')} demonstrations, "
                   f"tolerance {self.tolerance} s, relations {self.relations}, "
                   f"fallback {self.fallback or 'end session'})", "", "nodes:"]
        silent = never_timed_out(self)
        for n in sorted(self.nodes.values(), key=lambda n: (-n.start, n.label)):
            flags = [f for f, on in (("start", n.start), ("terminal", n.terminal),
                                     (f"never timed out: listens up to max_wait "
                                      f"{self.max_wait:g} s", n.label in silent)) if on]
            decides = "".join(f", decides {w:.2f} s after a {t} begins"
                              for t, w in sorted(n.decides.items()))
            yield (f"  {n.label:<10} duration {n.duration:6.2f} s  timeout {n.timeout:6.2f} s  "
                   f"seen {n.count:>5}  {'waits' if n.waits else 'acts during responses'}"
                   f"{decides}{'  [' + ', '.join(flags) + ']' if flags else ''}")
        yield from ["", "edges:"]
        for e in self.edges:
            yield (f"  {e.origin:<10} --{e.trigger}--> {e.destination:<10} "
                   f"wait {e.wait:6.2f} s  seen {e.count:>5}")
        heard = listens_for(self)
        yield from ["", "role groups (members share the occurrence count K, the decision tables "
                    "and the responses listened for):"]
        for i, g in enumerate(self.groups):
            hears = sorted(set().union(*(heard.get(m, ()) for m in g.members)) - {"TIMEOUT"})
            yield (f"  group {i}: {', '.join(g.members)}; listen for "
                   f"{', '.join(hears) or 'nothing (timeout only)'}")
        yield from ["", "decisions (context features per role group; order n = features + 1):"]
        for g in self.groups:
            yield (f"  after {', '.join(g.members)}: context {'+'.join(g.features) or '(none)'}"
                   f" (order {len(g.features) + 1}), {len(g.tables[0].counts)} contexts"
                   f"{f', {g.ambiguous} ambiguous' if g.ambiguous else ''}")
            if g.comparisons:
                yield ("    R decided by " + "; ".join(f"{c} ({COMPARISON_NAMES[c]})"
                                                   for c in g.comparisons))
            if g.shares:
                yield ("    members share continuations and endings (context without L)")
            sel = g.selection
            if sel.get("criterion") == "leave-one-out":
                yield (f"    chosen by leave-one-out: {sel.get('score')} "
                       f"(runner-up {sel.get('runner_up')}: {sel.get('runner_up_score')}, "
                       f"{sel.get('candidates')} candidates)")
        if self.perception is not None:    # the perception model (tcg_bt.perception)
            yield from ["", self.perception.describe()]
        never = unheard(self)              # warned about at learning time too (tcg_bt.checks)
        if never:
            yield from ["", "never seen after (discarded there; a safety response belongs in a "
                        "tree branch):"]
            yield from (f"  {label} after {', '.join(actions)}" for label, actions in never.items())

    def to_dot(self) -> str:
        """Graphviz DOT in the style of the paper's Fig. 4 and 5."""
        return "\n".join(self.dot_lines())

    def dot_lines(self) -> Iterator[str]:
        """`to_dot`'s lines one at a time (`tcg-bt show --dot`)."""
        yield from ["digraph TCG {", "  rankdir=LR;", '  node [shape=circle, fontname="Helvetica"];']
        q = _dot_quote
        for n in sorted(self.nodes.values(), key=lambda n: n.label):
            shape = "doublecircle" if n.is_terminal else "circle"
            yield (f'  {q(n.label)} [shape={shape}];')
        starts = [n.label for n in self.nodes.values() if n.start]
        for s in sorted(starts):
            yield (f'  {q("__start_" + s)} [shape=point]; {q("__start_" + s)} -> {q(s)};')
        aliased = self._aliased()
        for e in self.edges:
            label = "T/O" if e.trigger == "TIMEOUT" else e.trigger
            color = ', color=red, fontcolor=red' if (e.origin, e.trigger) in aliased else ""
            yield (f'  {q(e.origin)} -> {q(e.destination)} [label={q(label)}{color}];')
        notes = [f"after {', '.join(g.members)}: R decided by {', '.join(g.comparisons)}"
                 for g in self.groups if g.comparisons and "R" in g.features]
        if notes:
            yield ("  labelloc=b; label=" + q("\n".join(notes)) + ";")
        yield "}"

    def _aliased(self) -> set[tuple[str, str]]:
        """(origin, trigger) pairs leading to more than one action: perceptual aliasing."""
        dests: dict[tuple[str, str], set[str]] = {}
        for e in self.edges:
            dests.setdefault((e.origin, e.trigger), set()).add(e.destination)
        return {k for k, v in dests.items() if len(v) > 1}


def listens_for(model: "TCGModel") -> dict[str, frozenset[str]]:
    """Per node, the responses that can trigger a transition from it: its own triggers and
    those of the other members of its role group. A response seen in training only after
    some of a group's actions (a rare safety response) is heard after all of them: the
    group's edges for it say where it leads (`TCGModel.allowed`)."""
    hit = model._caches.get("listens")
    if hit is not None:
        return hit
    out: dict[str, frozenset[str]] = {}
    for label, node in model.nodes.items():
        group = model.groups[node.group] if 0 <= node.group < len(model.groups) else None
        members = group.members if group is not None else (label,)
        heard = set(model.triggers.get(label, ()))
        for m in members:
            heard |= model.triggers.get(m, set())
        out[label] = frozenset(heard)
    model.cache("listens").update(out)
    return model._caches["listens"]


def never_timed_out(model: "TCGModel") -> frozenset[str]:
    """The nodes that go on to other actions but were never seen timing out (nor, where the
    group's context does not name the node, any member of its group): they have no learned
    reason to stop listening, so the policy listens up to `max_wait`, then falls back,
    never through another node's TIMEOUT edge."""
    hit = model._caches.get("never_timed_out")
    if hit is not None:
        return hit
    out = set()
    for label, node in model.nodes.items():
        group = model.groups[node.group] if 0 <= node.group < len(model.groups) else None
        own = group.members if group is not None and group.shares else (label,)
        if not node.terminal and model.triggers.get(label) and not any(
                TIMEOUT in model.triggers.get(m, ()) for m in own):
            out.add(label)
    model._caches["never_timed_out"] = frozenset(out)
    return model._caches["never_timed_out"]


def unheard(model) -> dict[str, tuple[str, ...]]:
    """Transition label -> the robot actions after which it is never heard, for the labels
    training saw after some actions but not after others: not among the responses the
    policy listens for there (`listens_for`: the node's own triggers and its role
    group's), so an observation of it there is discarded (`tcg_bt.checks` warns). Actions
    with no edge out (the session always ends there) have nothing to decide: left out."""
    heard = listens_for(model)
    deciding = {e.origin for e in model.edges}
    out: dict[str, tuple[str, ...]] = {}
    for label in sorted(model.transitions):
        if not any(label in h for h in heard.values()):
            continue        # never seen at all: the declared-but-never-occurs check says so
        never = tuple(a for a in sorted(model.nodes)
                      if a in deciding and label not in heard.get(a, ()))
        if never:
            out[label] = never
    return out


def mates(group: "Group", label: str) -> tuple[str, ...]:
    """The members of `group` that ITR factoring merged with `label` (one factor of L):
    they behave alike in every context they share, so they share their edges too."""
    lmap = group.factors.get("L")
    if not lmap or label not in lmap:
        return ()
    return tuple(m for m in group.members if m != label and lmap.get(m) == lmap[label])


def allowed_destinations(label: str, trigger: str, members: tuple[str, ...], shared: bool,
                         edge_counts: dict, triggers: dict, terminal: dict[str, int],
                         alike: tuple[str, ...] = ()) -> dict[str, int]:
    """See `TCGModel.allowed`: one rule for learning (model selection) and acting. `alike`:
    the members merged with `label` by ITR factoring (`mates`), whose edges it shares."""
    def union(labels, every: bool) -> dict[str, int]:
        out: dict[str, int] = {}
        for m in labels:
            for t in (triggers.get(m, ()) if every else (trigger,)):
                for dst, n in edge_counts.get((m, t), {}).items():
                    out[dst] = out.get(dst, 0) + n
        return out

    own = members if shared else (label,)
    out = union(own, False)
    if out and alike:
        # ...and the edges of its ITR-factor mates for a trigger it has edges for itself
        # (never a new trigger: a node that never timed out takes no mate's TIMEOUT edge)
        for dst, n in union(alike, False).items():
            out[dst] = out.get(dst, 0) + n
    ends = sum(terminal.get(m, 0) for m in own)
    if ends:
        out[END] = ends     # an ending is an own continuation: a terminal node's are known
    for labels, every in ((members, False), ((label,), True), (members, True)):
        if out:
            break
        out = union(labels, every)
    return out


def _dot_quote(text: str) -> str:
    """A DOT quoted string: labels are data, never DOT syntax (no injection of nodes or attributes)."""
    escaped = text.replace("\\", "\\\\").replace('"', '\\"')
    escaped = escaped.replace("\r", "\\r").replace("\n", "\\n")
    return '"' + "".join(c if c >= " " else " " for c in escaped) + '"'


def _key(k: tuple[str, ...]) -> str:
    return SEP.join(k) if k else "()"


def to_dict(model: TCGModel) -> dict[str, Any]:
    return {
        "format": FORMAT,
        "tolerance": model.tolerance,
        "relations": model.relations,
        "fallback": model.fallback,
        "max_wait": model.max_wait,
        "transitions": list(model.transitions),
        "nodes": {k: {f: v for f, v in asdict(n).items()
                      if f != "label" and (f != "decides" or v)}       # decides: when known
                  for k, n in sorted(model.nodes.items())},
        "edges": [asdict(e) for e in model.edges],
        "groups": [{
            "members": list(g.members),
            "features": list(g.features),
            "ambiguous": g.ambiguous,
            **({"comparisons": list(g.comparisons)} if g.comparisons else {}),
            **({"selection": g.selection} if g.selection else {}),
            "factors": {f: dict(sorted(m.items())) for f, m in g.factors.items()},
            "tables": [{"features": list(t.features),
                        **({"factors": {f: dict(sorted(m.items())) for f, m in t.factors.items()}}
                           if t.factors is not None else {}),
                        "counts": {_key(k): dict(sorted(c.items())) for k, c in sorted(t.counts.items())}}
                       for t in g.tables],
        } for g in model.groups],
        "summary": model.summary,
        **({"statistics": model.statistics} if model.statistics is not None else {}),
        **_perception_to_dict(model),
    }


# --- the optional perception model (tcg_bt.perception); files without it still load ---------

def _perception_to_dict(model: TCGModel) -> dict[str, Any]:
    return {} if model.perception is None else {"perception": model.perception.to_dict()}
