"""Algorithm 1: learn a TCG (structure, temporal contexts, factored n-grams) from demonstrations.

1. Structure: one node per distinct robot action, edges {origin, destination,
   trigger} with a transition label or TIMEOUT as trigger; mean durations and waits.
2. Contexts: for each decision (after each robot action) the features of
   `tcg_bt.context`; role groups are the actions that are alternatives at one
   decision (they share an occurrence counter).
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

import dataclasses
import gc
import numbers
from collections import defaultdict
from typing import Iterable, Iterator, Sequence

from .. import counting
from ..checks import Checker, warn, warn_coverage
from ..context import END, FEATURES
from ..demonstrations import Demonstration, check_label
from ..errors import InputError
from ..files import MAX_SECONDS
from ..model import Edge, Group, TCGModel, allowed_destinations, mates
from ..statistics import Statistics, count
from .ngrams import HISTORY_COST, MAX_CONTEXT, SLACK, examples_of, learn_group
from .perceived import overlaps, through_perception, with_floors
from .structure import nodes as structure_nodes, role_groups

__all__ = ["HISTORY_COST", "MAX_CONTEXT", "SLACK", "checked", "fit", "learn", "through_perception",
           "update"]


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
        if not perceived and counting.fast(demos, transitions):   # files: counted per plan
            stats = counting.count_stream(demos, transitions, tolerance, relations, sources, checker)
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
           check: bool = True) -> TCGModel:
    """The model of the old demonstrations and these, from the statistics the model kept:
    equal to learning from all of them at once."""
    if model.statistics is None:
        raise InputError("the model keeps no statistics to update (learn it with --keep-statistics)",
                         field="statistics")
    old = Statistics.from_dict(model.statistics)
    trans = set(transitions) | old.transitions
    checker = Checker(trans, old.tolerance) if check else None
    new = count(checked(demos, checker), trans, old.tolerance, old.relations,
                perceived=old.turns is not None)
    if checker is not None:
        warn(checker.findings())
    options = model.statistics.get("options") or {}     # null is "not given", as the check reads it
    out = fit(old.merged(new), tuple(options.get("features", FEATURES)),
              options.get("fallback", "auto"), True)
    if checker is not None:
        warn_coverage(out)
    return out


def fit(stats: Statistics, features: Sequence[str] = FEATURES, fallback: str | None = "auto",
        keep_statistics: bool = False) -> TCGModel:
    """Algorithm 1 from counted statistics (see `tcg_bt.statistics`)."""
    tol = stats.tolerance
    relations = stats.relations
    transitions = tuple(sorted(stats.transitions))
    nstats = stats.nodes
    labels = sorted(nstats)
    terminals = {label: nstats[label].terminal for label in labels}

    # --- 1. structure -------------------------------------------------------------------
    # Role groups: the destinations of one origin are alternatives at one decision.
    members, group_index = role_groups(labels, stats.edges)
    nodes, dests = structure_nodes(stats, group_index)
    edges = [Edge(o, dst, t, w.mean(), w.n) for (o, dst, t), w in sorted(stats.edges.items())]
    edge_counts: dict[tuple[str, str], dict[str, int]] = defaultdict(dict)
    for e in edges:
        edge_counts[(e.origin, e.trigger)][e.destination] = e.count
    triggers: dict[str, set[str]] = defaultdict(set)
    for (o, t) in edge_counts:
        triggers[o].add(t)

    def allowed(label: str, trigger: str, group: Group) -> dict[str, int]:
        return allowed_destinations(label, trigger, group.members, group.shares, edge_counts,
                                    triggers, terminals, mates(group, label))

    # --- 2. decision contexts -----------------------------------------------------------
    sequences, floors = stats.sequences, {}
    if stats.turns is not None:       # recorded through perception: what the filter keeps
        sequences, floors = through_perception(stats, group_index)
        for label, (triggered, overlapped) in overlaps(stats.turns, floors).items():
            if label in nodes:        # the demonstrator waited for the responses kept to end
                nodes[label] = dataclasses.replace(nodes[label],
                                                   waits=2 * overlapped <= triggered)
    examples = examples_of(sequences, len(members), group_index, stats.longest)

    # --- 3. context selection, ITR factoring, n-gram tables -------------------------------
    usable = [f for f in FEATURES if f in features]
    continuations = {o: set(ds) | ({END} if terminals[o] else set()) for o, ds in dests.items()}
    for label in labels:
        if terminals[label]:
            continuations.setdefault(label, {END})
    # the noise allowances only where perception evidently corrupted the recordings (a floor
    # dropped a detection, a decision was repaired): a clean set learns as without --perceived
    slack = SLACK if stats.turns is not None and sequences != stats.sequences else 0.0
    groups = [learn_group(group, examples[gi], usable, relations, allowed, continuations, slack)
              for gi, group in enumerate(members)]

    option = fallback
    if fallback == "auto":
        fallback = next((n for n in nodes if n.upper() == "ABORT"), None)
    elif fallback is not None and fallback not in nodes:
        raise InputError(f"fallback {fallback!r} is not an action of the demonstrations", field="fallback")
    summary = {"demonstrations": stats.demonstrations, "longest": stats.longest,
               "sources": list(stats.sources)}
    kept = None
    if keep_statistics:
        kept = {**stats.to_dict(), "options": {"features": list(features), "fallback": option}}
    model = TCGModel(nodes=nodes, edges=edges, groups=groups, transitions=transitions,
                     tolerance=tol, relations=relations, fallback=fallback,
                     max_wait=round(max(2.0 * stats.longest_response, 5.0), 3), summary=summary,
                     statistics=kept)
    model.perception = with_floors(stats.perception.model(tol), floors)   # tcg_bt.perception
    return model
