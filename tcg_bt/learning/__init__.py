"""Algorithm 1: learn a TCG (structure, temporal contexts, factored n-grams) from demonstrations.

1. Structure: one node per distinct robot action, edges {origin, destination,
   trigger} with a transition label or TIMEOUT as trigger; mean durations and waits.
2. Contexts: for each decision (after each robot action) the features of
   `tcg_bt.context`; role groups are the actions that are alternatives at one
   decision (they share an occurrence counter), split where the members are better
   counted apart (`counted_apart`).
3. Per role group, the context (n-gram order) is the smallest feature subset at
   which the training decisions are unambiguous; ITR factoring then merges the
   values of each feature that never lead to different actions in a shared
   context; back-off tables drop the occurrence index first, then history.
4. Learned through perception (`learn(perceived=True)`, `through_perception`): the
   recordings were made through the robot's recogniser; what the teacher did next is the
   label, perception errors are noise on the features. Fragments the teacher ignored set
   a floor per label (and onset); the TCG is counted from what that floor keeps, with
   the decisions the teacher evidently took on a missed or relabelled response counted
   with the trigger that explains them, and a share `SLACK` of conflicts counted as noise
   when choosing contexts.
"""
from __future__ import annotations

import contextlib
import dataclasses
import gc
import numbers
from collections import Counter, defaultdict
from typing import Iterable, Iterator, Sequence

from . import plan_counting
from ..checks import Checker, warn, warn_coverage
from ..context import END, FEATURES
from ..demonstrations import Demonstration, check_label
from ..errors import InputError
from ..limits import MAX_SECONDS
from ..model import Edge, Group, TCGModel, allowed_destinations, mates
from .statistics import Statistics, count
from .ngrams import HISTORY_COST, MAX_CONTEXT, SLACK, examples_of, learn_group, score
from .perceived import overlaps, through_perception, with_floors
from .structure import decides as decides_of, heard_alone, nodes as structure_nodes, role_groups

__all__ = ["HISTORY_COST", "MAX_CONTEXT", "SLACK", "checked", "counted_apart", "fit", "learn",
           "through_perception", "update"]


def learn(demos: Iterable[Demonstration], transitions: Iterable[str], tolerance: float = 0.05,
          relations: str = "allen", features: Sequence[str] = FEATURES,
          fallback: str | None = "auto", sources: Sequence[str] = (), check: bool = True,
          keep_statistics: bool = False, perceived: bool = False,
          clean: Iterable[Demonstration] = ()) -> TCGModel:
    """Learn a TCG. The result does not depend on the order of `demos`.

    `relations="point"` and `features=("L", "T")` give the baselines of the experiments.
    With `check`, a suspicious training set (see `tcg_bt.checks`) emits `LearningWarning`s.
    With `keep_statistics`, the model carries what it was counted from, so that
    `update` can add demonstrations later without the old files. With `perceived`, the
    demonstrations were recorded through the robot's recogniser: perception and TCG are
    learned together (`through_perception`), `clean` recordings (a few, hand-checked)
    weighing more in the perception model.
    """
    if not 0 <= tolerance <= MAX_SECONDS:
        raise InputError(f"tolerance must be a number from 0 to {MAX_SECONDS:g} s, got {tolerance}",
                         field="tolerance")
    transitions = list(transitions)
    for t in transitions:
        check_label(t, True, fld="transitions")
    enabled = gc.isenabled()
    gc.disable()      # no cycles are made here; full collections only cost time on big sets
    try:
        # one streaming pass: a demonstration at a time is checked and counted, so memory
        # holds the statistics, not the set (an iterator of demonstrations is never listed)
        checker = Checker(transitions, tolerance) if check else None
        if not perceived and plan_counting.fast(demos, transitions):   # files: counted per plan
            stats = plan_counting.count_stream(demos, transitions, tolerance, relations, sources, checker)
        else:
            stats = count(checked(demos, checker), transitions, tolerance, relations, sources,
                          perceived, clean)
        if not stats.demonstrations:
            raise InputError("no demonstrations to learn from")
        if checker is not None:
            warn(checker.findings())
        model = fit(stats, features, fallback, keep_statistics)
        if checker is not None:
            warn_coverage(model)    # responses heard after some actions but never after others
        return model
    finally:
        if enabled:
            gc.enable()


def counted_apart(members, examples, sequences, longest, groups, usable, relations, allowed,
                  continuations) -> list[tuple[str, ...]]:
    """The role groups whose members are better counted apart: each its own group, so that
    K is the occurrence of the action itself ("the sixth wipe, however often the robot
    paused between"), not of any member ("the sixth placement, whatever placement").
    Chosen by leave-one-out, as contexts are: apart must predict more than HISTORY_COST
    training decisions better than together (a count has many values too)."""
    out = []
    labels = {lab for seq in sequences for lab, *_ in seq}
    for gi, group in enumerate(members):
        total = sum(examples[gi].values())
        if len(group) < 2 or not total:
            continue
        together = score(groups[gi], examples[gi], allowed) * total
        if together >= total - HISTORY_COST:
            continue                    # nothing apart could predict better by the margin
        alone = {label: i for i, label in enumerate(group)}
        index = {label: alone.get(label, len(group)) for label in labels}
        apart = examples_of(sequences, len(group) + 1, index, longest)[:len(group)]
        if sum(apart, Counter()) == examples[gi]:
            continue                    # the counts agree: no member came after another
        right = 0.0
        for i, label in enumerate(group):
            if apart[i]:
                g = learn_group((label,), apart[i], usable, relations, allowed, continuations)
                right += score(g, apart[i], allowed) * sum(apart[i].values())
        if right > together + HISTORY_COST:
            out.append(group)
    return out


def check_action(a, where: str, fld: str) -> None:
    """An action made in code as the readers make them: a text label, finite times within
    `MAX_SECONDS` of zero, an end not before its start (a NaN, an infinite or a reversed
    action was learned as a node of that duration, and the model could not be saved)."""
    if not isinstance(a, tuple) or not hasattr(a, "label"):
        raise InputError(f"expected an Action, got {type(a).__name__}", where, field=fld)
    if not isinstance(a.label, str):
        raise InputError(f"a label must be text, got {type(a.label).__name__}", where,
                         field=f"{fld}.label")
    for key in ("start", "end"):
        t = getattr(a, key)
        if isinstance(t, bool) or not isinstance(t, numbers.Real) or not -MAX_SECONDS <= t <= MAX_SECONDS:
            raise InputError(f"{a.label}: time {t!r} is not a number of seconds within "
                             f"±{MAX_SECONDS:g}", where, field=f"{fld}.{key}")
    if a.end < a.start:
        raise InputError(f"{a.label} ends at {a.end} before it starts at {a.start}", where,
                         field=f"{fld}.end")


def checked(demos: Iterable[Demonstration], checker: Checker | None) -> Iterator[Demonstration]:
    """The demonstrations as they come, refused when they name the model's own markers
    (as the readers do, for demonstrations made in code) and fed to the checks."""
    seen: set[tuple[str, bool]] = set()
    for d in demos:
        if not isinstance(d, Demonstration):
            raise InputError(f"expected a Demonstration, got {type(d).__name__}", field="demos")
        where = d.source or d.name
        for i, a in enumerate(d.actions):
            check_action(a, where, f"actions[{i}]")
            if (a.label, a.transition) not in seen:
                seen.add((a.label, a.transition))
                check_label(a.label, a.transition, where)
        if checker is not None:
            checker.add(d)
        yield d


def update(model: TCGModel, demos: Iterable[Demonstration], transitions: Iterable[str] = (),
           check: bool = True, source: str | None = None) -> TCGModel:
    """The model of the old demonstrations and these, from the statistics the model kept:
    equal to learning from all of them at once. `source`: the model's file, which an error
    about its statistics names (`tcg-bt learn --update M`)."""
    if model.statistics is None:
        raise InputError("the model keeps no statistics to update (learn it with --keep-statistics)",
                         source, field="statistics")
    with _naming(source):
        old = Statistics.from_dict(model.statistics)
    trans = set(transitions) | old.transitions
    checker = Checker(trans, old.tolerance) if check else None
    new = count(checked(demos, checker), trans, old.tolerance, old.relations,
                perceived=old.turns is not None)
    if checker is not None:
        warn(checker.findings())
    options = model.statistics.get("options") or {}     # null is "not given", as the check reads it
    with _naming(source):
        merged = old.merged(new)
    out = fit(merged, tuple(options.get("features", FEATURES)), options.get("fallback", "auto"), True)
    if checker is not None:
        warn_coverage(out)
    return out


@contextlib.contextmanager
def _naming(source: str | None) -> Iterator[None]:
    """An error about the kept statistics that names no file names `source`, the model's."""
    try:
        yield
    except InputError as exc:
        if exc.path is not None or source is None:
            raise
        raise type(exc)(exc.reason, source, exc.line, exc.field) from None


def fit(stats: Statistics, features: Sequence[str] = FEATURES, fallback: str | None = "auto",
        keep_statistics: bool = False) -> TCGModel:
    """Algorithm 1 from counted statistics (see `tcg_bt.learning.statistics`)."""
    tol = stats.tolerance
    relations = stats.relations
    labels = sorted(stats.nodes)
    terminals = {label: stats.nodes[label].terminal for label in labels}

    # --- 1. structure: role groups (the destinations of one origin are alternatives at one
    # decision), nodes and edges
    members, group_index = role_groups(labels, stats.edges)
    nodes, dests = structure_nodes(stats, group_index)
    edges = [Edge(o, dst, t, w.mean(), w.n) for (o, dst, t), w in sorted(stats.edges.items())]
    allowed = _allowed_rule(edges, terminals)

    # --- 2. decision contexts (through perception: what the filter keeps)
    sequences, floors = stats.sequences, {}
    if stats.turns is not None:
        sequences, floors = _perceived(stats, nodes, group_index)
    examples = examples_of(sequences, len(members), group_index, stats.longest)

    # --- 3. context selection, ITR factoring, n-gram tables
    usable = [f for f in FEATURES if f in features]
    continuations = _continuations(dests, labels, terminals)
    # the noise allowances only where perception evidently corrupted the recordings (a floor
    # dropped a detection, a decision was repaired): a clean set learns as without --perceived
    slack = SLACK if stats.turns is not None and sequences != stats.sequences else 0.0
    groups = [learn_group(group, examples[gi], usable, relations, allowed, continuations, slack)
              for gi, group in enumerate(members)]
    if not slack and stats.turns is None:
        split = counted_apart(members, examples, sequences, stats.longest, groups, usable,
                              relations, allowed, continuations)
        if split:
            members = [g for g in members if g not in split] + [(m,) for g in split for m in g]
            members.sort()
            group_index = {label: gi for gi, group in enumerate(members) for label in group}
            nodes, dests = structure_nodes(stats, group_index)
            examples = examples_of(sequences, len(members), group_index, stats.longest)
            groups = [learn_group(group, examples[gi], usable, relations, allowed, continuations)
                      for gi, group in enumerate(members)]

    summary = {"demonstrations": stats.demonstrations, "longest": stats.longest,
               "sources": list(stats.sources)}
    kept = None
    if keep_statistics:
        kept = {**stats.to_dict(), "options": {"features": list(features), "fallback": fallback}}
    model = TCGModel(nodes=nodes, edges=edges, groups=groups,
                     transitions=tuple(sorted(stats.transitions)), tolerance=tol,
                     relations=relations, fallback=_fallback(fallback, nodes),
                     max_wait=round(max(2.0 * stats.longest_response, 5.0), 3), summary=summary,
                     statistics=kept)
    model.perception = with_floors(stats.perception.model(tol), floors)   # tcg_bt.perception
    return model


def _allowed_rule(edges: list[Edge], terminals: dict[str, bool]):
    """`allowed(label, trigger, group)`: the destinations a decision may choose after `label`
    on `trigger` (`tcg_bt.model.allowed_destinations`) over these edges."""
    edge_counts: dict[tuple[str, str], dict[str, int]] = defaultdict(dict)
    for e in edges:
        edge_counts[(e.origin, e.trigger)][e.destination] = e.count
    triggers: dict[str, set[str]] = defaultdict(set)
    for (o, t) in edge_counts:
        triggers[o].add(t)

    def allowed(label: str, trigger: str, group: Group) -> dict[str, int]:
        return allowed_destinations(label, trigger, group.members, group.shares, edge_counts,
                                    triggers, terminals, mates(group, label))
    return allowed


def _perceived(stats: Statistics, nodes: dict, group_index: dict[str, int]) -> tuple:
    """The sequences and floors of a set recorded through perception (`through_perception`),
    each node's `waits` (and so `decides`) set from the responses kept (in place)."""
    sequences, floors = through_perception(stats, group_index)
    for label, (triggered, overlapped) in overlaps(stats.turns, floors).items():
        if label in nodes:        # the demonstrator waited for the responses kept to end
            waits = 2 * overlapped <= triggered
            nodes[label] = dataclasses.replace(
                nodes[label], waits=waits,
                decides={} if waits else decides_of(stats.nodes[label], nodes[label].timeout,
                                                    stats.tolerance,
                                                    heard_alone(stats, group_index, label)))
    return sequences, floors


def _continuations(dests: dict, labels: list[str], terminals: dict[str, bool]) -> dict:
    """Each node's possible next actions, END included where it ended a demonstration."""
    out = {o: set(ds) | ({END} if terminals[o] else set()) for o, ds in dests.items()}
    for label in labels:
        if terminals[label]:
            out.setdefault(label, {END})
    return out


def _fallback(fallback: str | None, nodes: dict) -> str | None:
    """The fallback action: `auto` is the node called ABORT (any case) if there is one."""
    if fallback == "auto":
        return next((n for n in nodes if n.upper() == "ABORT"), None)
    if fallback is not None and fallback not in nodes:
        raise InputError(f"fallback {fallback!r} is not an action of the demonstrations", field="fallback")
    return fallback
