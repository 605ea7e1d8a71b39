"""Algorithm 2's inference: the next action of a decision's context, by the model's n-grams.

The learned context first; when it is unseen, its projections that keep what decides after
the trigger, then the fixed back-off chain; an unseen relation or occurrence index is read as
the seen ones it agrees with (generalisation). Every candidate is one the graph allows after
the trigger. The model is immutable, so each distinct context is inferred once and remembered.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

from ..context import END, FEATURES, PREFERENCE, TIMEOUT
from ..intervals import nearest, signs
from ..model import TCGModel


@dataclass
class Decision:
    """One selection: what, when, why."""

    time: float
    origin: str | None              # the node the decision was taken after (None: session start)
    action: str | None              # the next action; None ends the session
    probability: float = 1.0
    candidates: dict[str, float] = field(default_factory=dict)
    context: dict[str, str] = field(default_factory=dict)
    features: tuple[str, ...] = ()  # the context features the deciding n-gram used
    order: int = 1                  # n-gram order: len(features) + 1
    backoff: int = 0                # 0: the learned context; k: k back-off steps
    fallback: bool = False
    reason: str = ""

    @property
    def label(self) -> str:
        return self.action if self.action is not None else END

    def explain(self) -> str:
        ctx = " ".join(f"{f}={self.context[f]}" for f in self.features) or "-"
        cands = ", ".join(f"{a} {p:.2f}" for a, p in sorted(self.candidates.items(), key=lambda x: -x[1]))
        text = (f"t={self.time:.2f} after {self.origin or 'START'}: {self.label} "
                f"p={self.probability:.2f} order {self.order} [{ctx}]")
        if self.backoff:
            text += f" backoff {self.backoff}"
        if cands:
            text += f" candidates {{{cands}}}"
        if self.reason:
            text += f" ({self.reason})"
        return text


PREDICTIONS = 4096   # distinct contexts remembered per model (a session sees a few dozen)


def predict(model: TCGModel, ctx: dict[str, str]) -> Decision | None:
    """The n-gram inference with back-off; None when no action can be inferred.

    At every level the candidates are what the graph allows after the observed trigger
    (`TCGModel.allowed`); ties go to the evidence (the longer contexts' counts, then the
    edges'), never to a label's spelling. The model is immutable once loaded, so the
    inference is computed once per distinct context and remembered.
    """
    return predict_key(model, (ctx.get("L"), ctx.get("T"), ctx.get("R"), ctx.get("K"), ctx.get("H")),
                       ctx)


def predict_key(model: TCGModel, key: tuple, ctx: dict[str, str] | None = None) -> Decision | None:
    """`predict` of the context `ctx` whose features, in the order of FEATURES, are `key`
    (`ctx` None: the one of `key`, made only when the inference is not remembered)."""
    cache = model._caches.get("predict") or model.cache("predict")
    hit = cache.get(key, cache)
    if hit is cache:
        hit = _infer(model, dict(zip(FEATURES, key)) if ctx is None else ctx)
        if len(cache) >= PREDICTIONS:
            cache.clear()
        cache[key] = hit
    if hit is None:
        return None
    # a fresh copy that the caller may change (time, reason): the remembered one's fields,
    # its two dicts copied too (dataclasses.replace would run __init__ again, at twice the cost)
    out = object.__new__(Decision)
    fields = hit.__dict__.copy()
    fields["candidates"] = fields["candidates"].copy()
    fields["context"] = fields["context"].copy()
    out.__dict__ = fields
    return out


def _infer(model: TCGModel, ctx: dict[str, str]) -> Decision | None:
    label = ctx["L"]
    node = model.nodes.get(label)
    if node is None:
        return None
    group = model.groups[node.group]
    allowed = model.allowed(label, ctx.get("T", TIMEOUT))
    notes: list[str] = []
    ctx = dict(ctx)
    _read_unseen_k(group, ctx, notes)
    between = _read_unseen_r(model, group, ctx, notes)
    for level, table in enumerate(group.tables):
        if level == 1:       # the learned context is unseen: its sub-contexts that keep what
            #                  matters for this trigger come before the fixed back-off chain
            d = _lattice(model, group, ctx, allowed, between, notes)
            if d is not None:
                return d
        key = []
        for f in table.features:
            v = table.factor_map(group, f).get(ctx[f])
            if v is None:
                break
            key.append(v)
        else:
            counts = table.counts.get(tuple(key))
            if not counts:
                continue
            counts = {a: n for a, n in counts.items() if a in allowed}
            if between and "R" not in table.features:
                counts = {a: n for a, n in counts.items() if a in between} or counts
            if not counts:
                continue
            if group.comparisons and "R" in table.features:
                notes.append("R decided by " + ", ".join(group.comparisons))
            return _chosen(model, group, level, ctx, allowed, counts, table.features, notes)
    return None


def _read_unseen_k(group, ctx: dict[str, str], notes: list[str]) -> None:
    """An occurrence K never seen read as the highest seen below it (else the lowest), in
    place, with a note."""
    kmap = group.factors.get("K")
    if kmap is None or ctx.get("K") in kmap:
        return
    seen = _ordinals(kmap)
    if not seen:
        return
    try:
        k = int(ctx["K"])
    except (TypeError, ValueError):
        return
    below = [v for v in seen if v <= k]
    as_k = below[-1] if below else seen[0]
    notes.append(f"K={k} unseen, read as {as_k}")
    ctx["K"] = str(as_k)


def _read_unseen_r(model: TCGModel, group, ctx: dict[str, str], notes: list[str]) -> set[str]:
    """An unseen Allen relation generalised to a seen one (in place, with a note) or, when it
    lies between seen ones, the actions those lead to (the set returned; else empty)."""
    rmap = group.factors.get("R")
    if rmap is None or ctx.get("R") in rmap or model.relations != "allen":
        return set()
    # judged among the relations seen with the same trigger (and node, where the context
    # names it): a stale response seen only with TIMEOUT says nothing about an answer that
    # overlaps the action
    rel, why, near = _generalise(ctx["R"], _relations_with(group, ctx) or rmap, group.comparisons)
    if rel is not None:
        notes.append(why)
        ctx["R"] = rel
        return set()
    between = _leads_to(group, rmap, near) if near else set()
    if between:
        notes.append(f"relation {ctx['R']} unseen, between {', '.join(near)}")
    return between


def _chosen(model: TCGModel, group, level: int, ctx: dict[str, str], allowed: dict[str, int],
            counts: dict[str, int], features: tuple[str, ...], notes: list[str]) -> Decision:
    """The decision of a table's counts (already limited to what the graph allows): the most
    frequent action, ties to the evidence (`_evidence`)."""
    total = sum(counts.values())
    top = max(counts.values())
    tied = [a for a, n in counts.items() if n == top]
    best = tied[0] if len(tied) == 1 else \
        max(tied, key=lambda a: _evidence(model, group, level, ctx, allowed, a))
    return Decision(time=math.nan, origin=ctx["L"], action=None if best == END else best,
                    probability=counts[best] / total,
                    candidates={a: n / total for a, n in counts.items()},
                    context=ctx, features=tuple(features), order=len(features) + 1,
                    backoff=level, reason="; ".join(notes))


def _relevant(model: TCGModel, group, trigger_id: str | None) -> tuple[str, ...]:
    """The features of the group's context that decide the training decisions taken after
    this trigger (factor id of T): the fewest of them, by the learner's preference order, at
    which the learned table's rows of that trigger agree. Computed from the table itself."""
    main = group.tables[0]
    if "T" in main.features and trigger_id is None:
        return ()
    cache = model.cache("relevant")
    hit = cache.get((id(group), trigger_id))
    if hit is not None:
        return hit
    if "T" in main.features:
        j = main.features.index("T")
        rows = [(key, counts) for key, counts in main.counts.items() if key[j] == trigger_id]
    else:           # a context without the trigger: what decides over all its rows
        rows = list(main.counts.items())
    rest = [f for f in main.features if f != "T"]
    best: tuple[str, ...] = tuple(rest)
    for size in range(len(rest) + 1):
        found = None
        for subset in itertools.combinations(sorted(rest, key=PREFERENCE.index), size):
            idx = [main.features.index(f) for f in subset]
            agree: dict[tuple, set[str]] = {}
            for key, counts in rows:
                top = max(counts.values())
                agree.setdefault(tuple(key[i] for i in idx), set()).update(
                    a for a, n in counts.items() if n == top)
            if all(len(v) == 1 for v in agree.values()):
                found = subset
                break
        if found is not None:
            best = found
            break
    cache[(id(group), trigger_id)] = best
    return best


def _lattice(model: TCGModel, group, ctx: dict[str, str], allowed: dict[str, int],
             between: set[str], notes: list[str]) -> Decision | None:
    """Back-off for an unseen context, from the learned table itself: its projections onto
    fewer features, keeping the trigger and the features that decide after that trigger,
    largest first (a counting rule keeps K, a timing rule R, whatever the other features
    of the group's context are). None when no such projection has seen the context."""
    main = group.tables[0]
    ids = {}
    for f in main.features:
        v = group.factors.get(f, {}).get(ctx.get(f))
        if v is not None:
            ids[f] = v
    triggered = "T" in main.features
    if triggered and "T" not in ids:
        return None
    need = [f for f in _relevant(model, group, ids.get("T")) if f in ids]
    optional = [f for f in main.features if f in ids and f != "T" and f not in need]
    kept = len(need) + triggered + len(optional)
    for size in range(len(optional) - 1 if kept == len(main.features) else len(optional), -1, -1):
        for extra in itertools.combinations(optional, size):
            feats = [f for f in main.features if f == "T" or f in need or f in extra]
            if not feats:
                continue
            idx = [main.features.index(f) for f in feats]
            want = tuple(ids[f] for f in feats)
            counts: dict[str, int] = {}
            for key, row in main.counts.items():
                if tuple(key[i] for i in idx) == want:
                    for a, n in row.items():
                        if a in allowed:
                            counts[a] = counts.get(a, 0) + n
            if between and "R" not in feats:
                counts = {a: n for a, n in counts.items() if a in between} or counts
            if not counts:
                continue
            notes.append("unseen context: backed off to " + "+".join(feats))
            return _chosen(model, group, 1, ctx, allowed, counts, tuple(feats), notes)
    return None


def _ordinals(kmap: dict[str, str]) -> list[int]:
    out = []
    for v in kmap:
        try:
            out.append(int(v))
        except ValueError:
            pass
    return sorted(out)


def _relations_with(group, ctx: dict[str, str]) -> dict[str, str]:
    """The part of the group's relation factors seen, in the learned table, with the
    context's trigger and node (where the table has those features)."""
    main = group.tables[0]
    if "R" not in main.features:
        return {}
    j = main.features.index("R")
    fixed = []
    for f in ("T", "L"):
        if f in main.features:
            v = group.factors.get(f, {}).get(ctx.get(f))
            if v is None:
                return {}
            fixed.append((main.features.index(f), v))
    ids = {key[j] for key in main.counts if all(key[i] == v for i, v in fixed)}
    return {r: f for r, f in group.factors["R"].items() if f in ids}


def _generalise(rel: str, rmap: dict[str, str], comparisons: tuple[str, ...]
                ) -> tuple[str | None, str, list[str]]:
    """An unseen relation read as the seen ones it agrees with on the deciding end points
    (when they share one factor), else as its nearest conceptual neighbours (when they agree);
    else (None, "", the disagreeing neighbours)."""
    if comparisons:
        want = signs(rel, comparisons)
        same = sorted(r for r in rmap if want is not None and signs(r, comparisons) == want)
        if same and len({rmap[r] for r in same}) == 1:
            rep = (nearest(rel, same) or same)[0]
            return rep, (f"relation {rel} unseen, as {rep} by its end points "
                         f"({', '.join(comparisons)})"), same
    near = nearest(rel, rmap)
    if near and len({rmap[r] for r in near}) == 1:
        return near[0], f"relation {rel} unseen, as its neighbour {near[0]}", near
    return None, "", near


def _leads_to(group, rmap: dict[str, str], near: list[str]) -> set[str]:
    """The actions that the seen relations `near` lead to in the group's first table with R."""
    for table in group.tables:
        if "R" in table.features:
            j = table.features.index("R")
            fmap = table.factor_map(group, "R")
            ids = {fmap.get(r) for r in near}
            return {a for key, counts in table.counts.items() if key[j] in ids for a in counts}
    return set()


def _evidence(model: TCGModel, group, level: int, ctx: dict[str, str], allowed: dict[str, int],
              action: str) -> tuple:
    """How to break a tie between candidates: the longer contexts' counts over the keys that
    agree with what is known, then the edge counts, then the group's overall counts; the
    action's own frequency and duration last (label names never decide)."""
    longer = 0
    for table in group.tables[:level]:
        known = []
        for j, f in enumerate(table.features):
            v = table.factor_map(group, f).get(ctx[f])
            if v is not None:
                known.append((j, v))
        for key, counts in table.counts.items():
            if all(key[j] == v for j, v in known):
                longer += counts.get(action, 0)
    overall = sum(c.get(action, 0) for c in group.tables[-1].counts.values())
    dest = model.nodes.get(action)
    return (longer, allowed.get(action, 0), overall, dest.count if dest else 0,
            -(dest.duration if dest else 0.0))
