"""Algorithm 1's n-grams: per role group, context selection, ITR factoring, back-off tables.

The context (n-gram order) is the smallest feature subset at which the group's training
decisions are unambiguous, chosen among candidates by leave-one-out; ITR factoring merges
the values of each feature that never lead to different actions in a context they share;
back-off tables drop the occurrence index first, then history.
"""
from __future__ import annotations

import itertools
from collections import Counter, defaultdict
from typing import Sequence

from ..context import BACKOFF_ORDER, FEATURES, PREFERENCE, TIMEOUT, step_token
from ..intervals import COMPARISONS, signs
from ..model import Group, Table

__all__ = ["HISTORY_COST", "MAX_CONTEXT", "SLACK", "examples_of", "learn_group", "score"]

MAX_CONTEXT = 4
SLACK = 0.10         # learned through perception: this share of conflicts counts as noise
HISTORY_COST = 2     # training decisions a context with the history H must predict better


def _project(examples: Counter, idx: Sequence[int], maps: Sequence[dict | None] = ()) -> dict:
    """Counts of next actions per projected context key (column-wise: one pass in C per
    feature, then one per example)."""
    table: dict[tuple, dict[str, int]] = {}
    keys = list(examples)
    cols = []
    for j, i in enumerate(idx):
        col = [v[i] for v, _t in keys]
        m = maps[j] if maps else None
        cols.append(col if m is None else list(map(m.__getitem__, col)))
    projected = zip(*cols) if cols else itertools.repeat((), len(keys))
    for key, (_v, target), n in zip(projected, keys, examples.values()):
        row = table.get(key)
        if row is None:
            table[key] = {target: n}
        else:
            row[target] = row.get(target, 0) + n
    return table


def _conflicts(table: dict) -> int:
    """Training decisions that the majority action of their context gets wrong."""
    return sum(sum(c.values()) - max(c.values()) for c in table.values())


def _candidates(examples: Counter, allowed: Sequence[str], interchangeable: bool = True,
                slack: float = 0.0) -> list[tuple[tuple[str, ...], int]]:
    """The contexts worth comparing: every unambiguous one of the smallest size and of one
    more feature (a spurious small context is often as unambiguous as the right one on a
    handful of demonstrations); when none is unambiguous, the least ambiguous ones, the
    whole context among them (however many features it has beyond MAX_CONTEXT).

    A context without `L` treats the group's members as one (they share continuations and
    endings); that is offered only when the graph shows them `interchangeable`.
    """
    scored = []
    smallest = None
    # recorded through perception, a share `slack` of the decisions may be wrong however
    # right the context (a missed or relabelled response): that many conflicts count as none
    allow = int(slack * sum(examples.values()))
    for size in range(0, len(allowed) + 1):
        if smallest is not None and size > smallest + 1 and not slack:
            break                      # larger ones are never offered
        if size > MAX_CONTEXT and (smallest is not None or slack):
            break
        # beyond MAX_CONTEXT only the whole context, and only when no smaller one decides
        # the training decisions: a rule that reads the count, the previous step and the
        # relation ("two silences in a row", "the fourth prompt") is then decided where it
        # was demonstrated, instead of by the least ambiguous four of its five features
        for subset in itertools.combinations(allowed, size):
            if not interchangeable and "L" in allowed and "L" not in subset:
                continue
            idx = [FEATURES.index(f) for f in subset]
            scored.append((subset, _conflicts(_project(examples, idx))))
            if scored[-1][1] <= allow and smallest is None:
                smallest = size
    if slack:       # ... beyond the fewest conflicts any context has (the noise floor)
        allow += min(c for _, c in scored)
    clean = [s for s in scored if s[1] <= allow]
    if clean:
        smallest = len(clean[0][0])
        return [s for s in clean if len(s[0]) <= smallest + 1]
    least = min(c for _, c in scored)
    return [s for s in scored if s[1] == least]


def _comparisons(examples: Counter, subset: tuple[str, ...], conflicts: int) -> tuple[str, ...]:
    """The fewest end-point comparisons of R that decide as well as the whole relation."""
    if "R" not in subset:
        return ()
    def wrong(comps: tuple[str, ...], feats: tuple[str, ...]) -> int:
        idx = [FEATURES.index(f) for f in feats]
        j = feats.index("R")
        table: dict[tuple, Counter] = defaultdict(Counter)
        for (values, target), n in examples.items():
            key = [values[i] for i in idx]
            sg = signs(key[j], comps)
            key[j] = key[j] if sg is None else sg
            table[tuple(key)][target] += n
        return _conflicts(table)

    for size in range(0, len(COMPARISONS) + 1):
        deciding = [c for c in itertools.combinations(COMPARISONS, size)
                    if wrong(c, subset) <= conflicts]
        if len(deciding) > 1:
            # Several decide the whole context (other features, K above all, can separate
            # a handful of demonstrations on their own): the one that also decides with
            # only the trigger beside it is the rule, the others fit by coincidence.
            deciding.sort(key=lambda c: wrong(c, ("T", "R")))
        if deciding:
            return deciding[0]
    return COMPARISONS


def _factor(examples: Counter, subset: tuple[str, ...], continuations: dict[str, set[str]] | None = None,
            comparisons: tuple[str, ...] = ()) -> dict[str, dict[str, str]]:
    """ITR factoring: per feature, merge values that never lead to different actions
    in a context they share (features are factored one after the other).

    Values are visited by evidence (most frequent first), never by spelling; occurrence
    indices are ordinal, so K merges only neighbouring values (ranges such as 1, 2-5, 6).
    """
    idx = [FEATURES.index(f) for f in subset]
    maps: list[dict | None] = [None] * len(subset)
    for j, f in enumerate(subset):
        freq, behaviour = _behaviour(examples, idx, maps, j)
        if f == "K":
            factors = _ordinal_factors(freq, behaviour)
        else:
            factors = _evidence_factors(f, freq, behaviour, continuations, comparisons)
            factors.sort(key=min)   # ids numbered by spelling only for a stable file; they mean nothing
        maps[j] = {v: str(fi) for fi, fac in enumerate(factors) for v in fac}
    return {f: maps[j] for j, f in enumerate(subset)}


def _behaviour(examples: Counter, idx: list[int], maps: list, j: int) -> tuple[Counter, dict]:
    """For feature `j` of a context (the features before it factored by `maps`): each value's
    evidence and its behaviour, the majority action per rest of the context it was seen in
    (a tie is the set of the tied, never a label's spelling)."""
    by_rest: dict[tuple, dict[str, str]] = defaultdict(dict)
    for key, counts in _project(examples, idx, maps).items():
        rest = key[:j] + key[j + 1:]
        if len(counts) == 1:
            by_rest[rest][key[j]] = next(iter(counts))
        else:
            top = max(counts.values())
            tied = [a for a, n in counts.items() if n == top]
            by_rest[rest][key[j]] = tied[0] if len(tied) == 1 else frozenset(tied)
    freq: Counter = Counter()
    for v, n in examples.items():
        freq[v[0][idx[j]]] += n
    return freq, {v: {r: m[v] for r, m in by_rest.items() if v in m} for v in freq}


def _ordinal_factors(freq: Counter, behaviour: dict) -> list[list[str]]:
    """Occurrence indices merged with their neighbours only, in order (ranges)."""
    factors: list[list[str]] = []
    unions: list[dict] = []     # per factor, what its members do (they agree, so one dict):
    #                             checking a value against it is checking it against each
    for v in sorted(freq, key=_ordinal):
        if factors and _compatible(behaviour[v], unions[-1]):
            factors[-1].append(v)
            unions[-1].update(behaviour[v])
        else:
            factors.append([v])
            unions.append(dict(behaviour[v]))
    return factors


def _evidence_factors(f: str, freq: Counter, behaviour: dict, continuations, comparisons) -> list[list[str]]:
    """Values of feature `f` merged by evidence: each, most frequent first, joins the first
    factor it agrees with where the graph allows it."""
    # robot actions merge only when the graph shows them interchangeable
    if f == "L" and continuations is not None:
        graph = lambda v, w: bool(continuations.get(v, set()) & continuations.get(w, set()))
    elif f == "T":
        # responses never merge: two that agree wherever both were seen can still
        # mean different things where only one was (a timed answer and a counted
        # one); which response it was is the n-gram's input, and back-off
        # generalises across them where the context is unseen
        graph = lambda v, w: False
    elif f == "R" and comparisons:
        # relations merge only when they agree on the end points that decide
        graph = lambda v, w: (signs(v, comparisons) is None or signs(w, comparisons) is None
                              or signs(v, comparisons) == signs(w, comparisons))
    else:
        graph = lambda v, w: True
    # a relation merges only with relations seen in a context they share (leading to
    # the same actions there): never seen in one context is no evidence of one meaning
    shared = (lambda b, u: any(r in u for r in b)) if f == "R" else (lambda b, u: True)
    factors: list[list[str]] = []
    unions: list[dict] = []     # per factor, what its members do (as in `_ordinal_factors`)
    for v in sorted(freq, key=lambda v: _visit_order(v, freq, behaviour)):
        for fac, union in zip(factors, unions):
            if _compatible(behaviour[v], union) and shared(behaviour[v], union) \
                    and all(graph(v, w) for w in fac):
                fac.append(v)
                union.update(behaviour[v])
                break
        else:
            factors.append([v])
            unions.append(dict(behaviour[v]))
    return factors


def _visit_order(v: str, freq: Counter, behaviour: dict) -> tuple:
    """The order in which ITR factoring visits a feature's values: by evidence (most
    frequent first, then the most contexts seen), then by the shape of what they lead to;
    spelling only when all of that ties, so that renaming labels changes no merge the
    data decides."""
    leads = Counter(behaviour[v].values())
    return (-freq[v], tuple(sorted(leads.values(), reverse=True)), v == TIMEOUT, v)


def _ordinal(v: str) -> tuple[int, str]:
    try:
        return (int(v), "")
    except ValueError:
        return (0, v)


def _compatible(a: dict, b: dict) -> bool:
    return all(b[r] == t for r, t in a.items() if r in b)


def _fit(members: tuple[str, ...], examples: Counter, subset: tuple[str, ...], conflicts: int,
         relations: str, continuations: dict[str, set[str]] | None = None) -> Group:
    """The group's n-gram for one context: factoring and a back-off chain, each table
    factored for its own features."""
    chain = [subset]
    for f in BACKOFF_ORDER:
        if f in chain[-1]:
            chain.append(tuple(x for x in chain[-1] if x != f))
    comps = _comparisons(examples, subset, conflicts) if relations == "allen" else ()
    tables = []
    for feats in chain:
        idx = [FEATURES.index(f) for f in feats]
        factors = _factor(examples, feats, continuations, comps)
        table = _project(examples, idx, [factors[f] for f in feats])
        tables.append(Table(tuple(feats), {k: dict(sorted(c.items())) for k, c in table.items()},
                            factors if tables else None))
        if len(tables) == 1:
            main = factors
    return Group(members=members, features=subset, factors=main, tables=tables,
                 ambiguous=conflicts, comparisons=comps)


def _loo(group: Group, examples: Counter, allowed) -> float:
    """Leave-one-out over counts: each training decision predicted from the counts without
    it (a subtraction), backing off as at run time; the share predicted right."""
    right = total = 0
    graphs: dict[tuple[str, str], dict[str, int]] = {}
    lookups = [(table, [(FEATURES.index(f), table.factor_map(group, f)) for f in table.features])
               for table in group.tables]
    for (values, target), n in examples.items():
        total += n
        lt = (values[0], values[1])
        graph = graphs.get(lt)
        if graph is None:
            graph = graphs[lt] = allowed(values[0], values[1], group)
        for table, lookup in lookups:
            key = tuple(fmap[values[i]] for i, fmap in lookup)
            counts = dict(table.counts.get(key, {}))
            counts[target] = counts.get(target, 0) - 1
            counts = {a: c for a, c in counts.items() if c > 0 and a in graph}
            if counts:
                top = max((counts[a], graph[a]) for a in counts)
                tied = [a for a in counts if (counts[a], graph[a]) == top]
                # a tie is a guess among the tied: credit its chance, never a label's spelling
                right += n * (target in tied) / len(tied)
                break
    return right / total if total else 1.0


def score(group: Group, examples: Counter, allowed) -> float:
    """The share of the group's training decisions that leave-one-out predicts right (each
    from the counts without it, backing off as at run time)."""
    return _loo(group, examples, allowed)


def learn_group(members: tuple[str, ...], examples: Counter, allowed_features: Sequence[str],
                 relations: str, allowed, continuations: dict[str, set[str]],
                 slack: float = 0.0) -> Group:
    # Members are interchangeable when every two of them have a continuation in common
    # (the placements all go on to PICK); REWARD (only END) and PROMPT are not.
    interchangeable = all(continuations.get(a, set()) & continuations.get(b, set())
                          for a, b in itertools.combinations(members, 2))
    candidates = _candidates(examples, allowed_features, interchangeable, slack)
    # Where the group hears more than one response, the context keeps the trigger: which
    # response it was is the n-gram's input, and dropping it would read a rare response (a
    # safety label) as the common one at the same relation. Where a context is unseen,
    # back-off generalises across responses instead.
    heard = {values[1] for values, _ in examples} - {TIMEOUT}
    if len(heard) > 1 and any("T" in c for c, _ in candidates):
        candidates = [(c, n) for c, n in candidates if "T" in c]
    fits = [_fit(members, examples, subset, c, relations, continuations) for subset, c in candidates]
    if len(fits) == 1:
        group = fits[0]
        group.selection = {"criterion": "only candidate"}
        return group
    # The history must earn its place: a previous step has many values, so on a handful of
    # demonstrations it separates decisions by chance more often than a count or a relation
    # does; a context with H wins only when it predicts more than HISTORY_COST training
    # decisions better (leave-one-out) than one without. Ties: without H, then the smaller
    # context, then the preference order.
    cost = HISTORY_COST / (sum(examples.values()) or 1)
    loo = [_loo(g, examples, allowed) for g in fits]
    # learned through perception, between equals the context that keeps the trigger: a
    # rare response (a wave-off among reaches) is singled out by noise in leave-one-out
    scored = sorted((-round(loo[i] - cost * ("H" in g.features), 9),
                     bool(slack) and "T" not in g.features, "H" in g.features,
                     len(g.features), tuple(sorted(PREFERENCE.index(f) for f in g.features)), i)
                    for i, g in enumerate(fits))
    best, runner = scored[0][-1], scored[1][-1]
    group = fits[best]
    group.selection = {"criterion": "leave-one-out", "score": round(loo[best], 4),
                       "runner_up": "+".join(fits[runner].features) or "()",
                       "runner_up_score": round(loo[runner], 4), "candidates": len(fits)}
    return group


def examples_of(sequences: Counter, ngroups: int, group_index: dict[str, int], longest: int
                ) -> list[Counter]:
    """Per role group, the training decisions as (feature values in the order of FEATURES,
    next action) -> how often: the n-gram's counts before any selection."""
    examples: list[Counter] = [Counter() for _ in range(ngroups)]
    ordinals = [str(k) for k in range(longest + 2)]   # str(k), made once
    nord = len(ordinals)
    for seq, times in sequences.items():
        occurrence = [0] * ngroups
        previous = "START"
        for label, t, r, target in seq:
            g = group_index[label]
            k = occurrence[g] = occurrence[g] + 1
            # in the order of FEATURES: L, T, R, K, H (dict.get: no Counter.__missing__ call)
            key = ((label, t, r, ordinals[k] if k < nord else str(k), previous), target)
            ex = examples[g]
            ex[key] = ex.get(key, 0) + times
            previous = step_token(label, t)
    return examples
