"""Learning through perception: the recordings were made through the robot's recogniser.

What the teacher did next, and when, is the label, perception errors are noise on the
features: fragments the teacher ignored (the next action was likelier without them, or came
as late after them as after silence) set a floor per label (and onset), the TCG is counted from
what that floor keeps, and the decisions the teacher evidently took on a missed or
relabelled response are counted with the trigger that explains them.
"""
from __future__ import annotations

import dataclasses
from collections import Counter, defaultdict

from ..context import END, NONE, TIMEOUT
from ..perception import CLEAN_WEIGHT, MIN_IGNORED, bin_edge, clean_evidence, fragment_floor
from .statistics import Statistics
from .turns import derive

__all__ = ["AFTER", "DURING", "overlaps", "seconds", "through_perception", "with_floors"]


ROUNDS = 5     # at most this many rounds of judging detections and re-counting the TCG
# the onset of a detection against the robot action (its relation R): begun while the action
# was going on, or after it; each has a floor of its own where its detections show one
DURING, AFTER = "during", "after"
ONSET = {r: DURING for r in ("s", "d", "f", "e", "si", "oi")}
ONSETS = True
DECISIVE = 0.25   # a detection is judged when the teacher's action is likelier by this much
                  # one way (an INCORRECT and a silence both lead to PROMPT: neither)


def through_perception(stats: Statistics, groups: dict[str, int] | None = None
                       ) -> tuple[Counter, dict]:
    """The TCG's sequences as the run-time filter would have kept the detections, and per
    label (floor bin or None, (acted on, ignored)): the perception model and the TCG
    learned together from recordings made through the robot's recogniser.

    What the teacher did next is the label. A detection that was (or, once the fragments
    before it are dropped, would be) the trigger of a decision is judged against the TCG
    counted so far: *ignored* when the teacher's next action is likelier after the
    alternative (the previous detection kept, or a timeout) than after it, *acted on*
    when it is likelier after it. Per label, the floor is the duration below which
    ignored detections outweigh acted-on ones (`fragment_floor`; a clean recording's
    responses weigh `CLEAN_WEIGHT` acted-on ones). The TCG is re-counted with detections
    below the floor dropped, and the judging repeated until the floors stay put (at most
    `ROUNDS`). Everything is read off the merged counts (`Statistics.turns`), so `--update`
    and `--jobs` give the model of one pass; the cost is the turns kept: one entry per
    distinct recording, every detection of it (a bin, a relation, a label).
    """
    turns = stats.turns
    labels = sorted(stats.transitions)
    clean = clean_evidence(stats.clean, labels)
    floors: dict[str, int | None] = {}
    evidence: dict = {}
    waits = _silences(stats, turns)
    for _ in range(ROUNDS):
        acted, ignored = _judged(turns, _keeper(floors), waits)
        new, evidence = _floors(labels, acted, ignored, clean)
        if new == floors:
            break
        floors = new
    keep = _keeper(floors)
    out: Counter = Counter()
    for seq, n in turns.items():
        out[derive(seq, keep)] += n
    for _ in range(ROUNDS):     # a repair makes the others' contexts clearer
        fixed = _repaired(out)
        if fixed == out:
            break
        out = fixed
    if groups is not None:
        clean_seqs = Counter({seq: CLEAN_WEIGHT * n for seq, n in stats.clean_sequences.items()
                              if all(step[0] in groups for step in seq)})
        out = _owned(out, groups, clean_seqs)
    return out, {key: (floors.get(key), evidence.get(key, (0.0, 0.0)))
                 for key in sorted(set(floors) | set(evidence), key=str)}


HASTE = 0.5     # the teacher answers a response within this share of the wait after silence


def _silences(stats: Statistics, turns: Counter) -> dict[str, float]:
    """Per robot action whose responses the teacher answered much sooner than silence: how
    long the teacher waited after it when nothing was perceived (the mean timeout wait,
    `NodeStats.timeout`). Sooner: the median wait after the detection that triggered a
    decision, counted from when both it and the action had ended, is at most `HASTE` of
    that. Elsewhere (the teacher acts as soon after a response as after silence, as
    packaging's placements follow the PICK) the teacher's timing tells nothing."""
    after: dict[str, Counter] = defaultdict(Counter)
    for seq, n in turns.items():
        for a, nxt, pre, cands in seq:
            if nxt != END and cands and len(cands[-1]) > 4:
                after[a][cands[-1][4]] += n
    out = {}
    for a, c in after.items():
        node = stats.nodes.get(a)
        if node is None or node.timeout.n < MIN_IGNORED:
            continue
        silence, run, half = node.timeout.mean(), 0, sum(c.values()) / 2
        for b in sorted(c):
            run += c[b]
            if run >= half:
                if bin_edge(b) <= HASTE * silence:
                    out[a] = silence
                break
    return out


def _timed(a: str, c: tuple, waits: dict[str, float]) -> int:
    """Whether the teacher's timing shows detection `c` of a decision after action `a`
    ignored (1: the next action came as late after it as after silence, `HASTE` of the
    wait or later), acted on (-1: sooner), or tells nothing (0: see `_silences`)."""
    silence = waits.get(a)
    if silence is None or len(c) < 5:
        return 0
    return 1 if bin_edge(c[4]) >= HASTE * silence else -1


def _judged(turns: Counter, keep, waits: dict[str, float] | None = None) -> tuple[dict, dict]:
    """Per label and per (label, onset): the duration bins of the detections the teacher
    acted on and of those the teacher ignored, judged against the TCG counted from what
    `keep` keeps (`through_perception`); where the next action says neither (it is as
    likely after the detection as without it), by the teacher's timing (`_timed`)."""
    waits = waits or {}
    table: dict[tuple, Counter] = defaultdict(Counter)
    for seq, n in turns.items():
        for a, t, r, nxt in derive(seq, keep):
            table[(a, t, r)][nxt] += n

    def share(key, nxt):
        c = table.get(key)
        return c[nxt] / sum(c.values()) if c else 0.0
    acted: dict = defaultdict(Counter)
    ignored: dict = defaultdict(Counter)
    for seq, n in turns.items():
        for a, nxt, pre, cands in seq:
            if nxt == END:
                continue
            alt_pre = (TIMEOUT, pre[1] if pre is not None and keep(pre) else NONE)
            for i in range(len(cands) - 1, -1, -1):
                c = cands[i]
                before = next((d for d in reversed(cands[:i]) if keep(d)), None)
                alt = (before[0], before[1]) if before is not None else alt_pre
                with_c, without = share((a, c[0], c[1]), nxt), share((a, *alt), nxt)
                cls = ONSET.get(c[1], AFTER)
                timed = 0 if abs(with_c - without) >= DECISIVE else _timed(a, c, waits)
                if without >= with_c + DECISIVE or timed > 0:
                    ignored[c[0]][c[2]] += n
                    ignored[(c[0], cls)][c[2]] += n
                elif with_c >= without + DECISIVE or timed < 0:
                    acted[c[0]][c[2]] += n
                    acted[(c[0], cls)][c[2]] += n
                if keep(c):
                    break       # the trigger: the detections before it decided nothing
    return acted, ignored


def _floors(labels: list[str], acted: dict, ignored: dict, clean: dict) -> tuple[dict, dict]:
    """The floor bin per label and per (label, onset) where its evidence shows one, and the
    evidence (acted on, ignored) of each (`fragment_floor`; a clean recording's responses
    weigh as acted on at either onset)."""
    new, evidence = {}, {}
    for key in [*labels, *((label, cls) for label in labels for cls in (DURING, AFTER))]:
        label = key if isinstance(key, str) else key[0]
        act = dict(acted.get(key, {}))
        ign = dict(ignored.get(key, {}))
        for b, w in clean.get(label, {}).items():    # a clean response: either onset
            act[b] = act.get(b, 0.0) + w
        floor = fragment_floor(act, ign)
        if floor is not None or isinstance(key, str):
            new[key] = floor
        evidence[key] = (round(sum(act.values()), 6), round(sum(ign.values()), 6))
    return new, evidence


def seconds(b: int | None) -> float:
    return 0.0 if b is None else round(bin_edge(b), 6)


def _keeper(floors: dict):
    """Whether the floors (bins per label, and per label and onset) keep a detection."""
    def keep(c):
        f = floors.get((c[0], ONSET.get(c[1], AFTER)), floors.get(c[0])) if ONSETS \
            else floors.get(c[0])
        return f is None or c[2] >= f
    return keep


DOUBTED = 1 / 3     # ... and only a decision its context leads to at most this often is doubted
CONFUSED = 2.0      # a relabelled response: its true label answers so this many times as often
OWNS = 2.0          # a context owns an action no context mostly leads to when it leads to it
                    # at least this many times as often as the decisions after the action do


def _owned(sequences: Counter, groups: dict[str, int], clean: Counter = Counter()) -> Counter:
    """The sequences with the decisions that contradict the teacher's evident policy
    counted with a trigger that explains them. The teacher acts on what happened, never on
    noise: every action the teacher took after an action is the policy's answer to some
    context (action, trigger, relation, occurrence K). Each context's answer is its most
    common next action; an action that is no context's most common (a REWARD after a
    CORRECT that perception as often relabelled or faked) is the answer of the context that
    leads to it most often, when that is at least `OWNS` times its share after the action.
    A decision whose context answers otherwise, while another context of the same action
    and K answers with its next action, took that context's trigger: the one with the
    same relation when there is one (a relabelled response), else the most common. The
    decisions of clean recordings (`clean`, weighed) are counted with the rest; a context
    they show answers as they do."""
    table: dict[tuple, Counter] = defaultdict(Counter)
    truth: dict[tuple, Counter] = defaultdict(Counter)
    for seq, n in clean.items():
        for ctx, nxt in _contexts(seq, groups):
            truth[ctx][nxt] += n
    for seq, n in list(sequences.items()) + list(clean.items()):
        for ctx, nxt in _contexts(seq, groups):
            table[ctx][nxt] += n
    answer = _answers(table, truth)
    confused = _confused(table, answer)
    by_answer: dict[tuple, list] = defaultdict(list)    # (action, K, next) -> contexts, most common first
    for ctx, x in answer.items():
        by_answer[(ctx[0], ctx[3], x)].append((-sum(table[ctx].values()), ctx))
    for v in by_answer.values():
        v.sort()
    out: Counter = Counter()
    for seq, n in sequences.items():
        steps = []
        for (a, t, r, k), nxt in _contexts(seq, groups):
            c = table[(a, t, r, k)]
            if (a, t, r, k) in confused and nxt == answer[(a, t, r, k)]:
                t = confused[(a, t, r, k)]
            elif answer[(a, t, r, k)] != nxt and by_answer.get((a, k, nxt)) \
                    and c[nxt] <= DOUBTED * sum(c.values()):
                owners = [ctx for _, ctx in by_answer[(a, k, nxt)]]
                same = [ctx for ctx in owners if ctx[2] == r and ctx[1] != TIMEOUT and t != TIMEOUT]
                t, r = (same or owners)[0][1:3]
            steps.append((a, t, r, nxt))
        out[tuple(steps)] += n
    return out


def _contexts(seq, groups: dict[str, int]):
    """Each step of a sequence as its context (action, trigger, relation, K: the occurrence
    of the action's role group) and the next action."""
    occurrence: dict[int, int] = defaultdict(int)
    for a, t, r, nxt in seq:
        g = groups.get(a, -1)
        occurrence[g] += 1
        yield (a, t, r, occurrence[g]), nxt


def _answers(table: dict, truth: dict) -> dict:
    """Each context's answer (`_owned`): its most common next action, as the clean recordings
    show it where they do, and an action no context answers given to the context that leads
    to it most often, when that is at least `OWNS` times its share after the action."""
    after: dict[str, Counter] = defaultdict(Counter)
    for ctx, c in table.items():
        after[ctx[0]].update(c)
    answer = {ctx: max(sorted(c), key=c.__getitem__) for ctx, c in table.items()}
    answer.update({ctx: max(sorted(c), key=c.__getitem__) for ctx, c in truth.items()})
    answered = {(ctx[0], x) for ctx, x in answer.items()}
    for a, c in sorted(after.items()):
        total = sum(c.values())
        for x in sorted(c):
            if (a, x) in answered:
                continue
            base = c[x] / total
            best = max(((table[ctx][x] / sum(table[ctx].values()), sum(table[ctx].values()), ctx)
                        for ctx in table if ctx[0] == a and table[ctx][x]), default=None)
            if best is not None and best[0] >= OWNS * base:
                answer[best[2]] = x
    return answer


def _confused(table: dict, answer: dict) -> dict[tuple, str]:
    """The contexts whose relation turns a trigger's answer round, where another label with
    the same relation answers as it does, and rarely beside the trigger's own answer: a
    relabelled response (an INCORRECT heard as CORRECT as the PROMPT ends), not the
    teacher's rule; each mapped to the label it came from."""
    coarse: dict[tuple, Counter] = defaultdict(Counter)
    for (a, t, r, k), c in table.items():
        if t != TIMEOUT:
            coarse[(a, t, k)].update(c)
    confused: dict[tuple, str] = {}
    for (a, t, r, k), c in sorted(table.items()):
        if t == TIMEOUT or (a, t, k) not in coarse:
            continue
        whole = coarse[(a, t, k)]
        main = max(sorted(whole), key=whole.__getitem__)
        own = answer[(a, t, r, k)]
        if own == main:
            continue
        # ... the label it came from answering so, and rarely beside that label's answers or
        # the label's own main one (a recogniser relabels at most a quarter of a label)
        other = sorted(t2 for (a2, t2, r2, k2), x in answer.items()
                       if (a2, r2, k2) == (a, r, k) and t2 not in (t, TIMEOUT) and x == own
                       and table[(a2, t2, r2, k2)][x] >= CONFUSED * c[own]
                       and c[own] <= MISSED * max(whole[main], table[(a2, t2, r2, k2)][x]))
        if other:
            confused[(a, t, r, k)] = other[0]
    return confused


def overlaps(turns: Counter, floors: dict) -> dict[str, tuple[int, int]]:
    """Per action, the decisions triggered by a detection the floors keep, and how many of
    them the next action began while that detection was still going on."""
    out: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    keep = _keeper({k: v[0] for k, v in floors.items()})
    for seq, n in turns.items():
        for a, nxt, pre, cands in seq:
            if nxt == END:
                continue
            for c in reversed(cands):
                if keep(c):
                    out[a][0] += n
                    out[a][1] += n * c[3]
                    break
    return {a: (t, o) for a, (t, o) in out.items()}


UNEXPLAINED = 0.5   # a decision whose action follows its perceived context at most this often
                    # (and is not its most common) ...
EXPLAINED = 0.8     # ... and another trigger of the same action at least this often
SUPPORT = 5         # (each context seen at least this many times) ...
MISSED = 0.25       # ... at most this many times as often as after that trigger: a response
                    # perception missed or relabelled (a recogniser loses at most a quarter)


def _repaired(sequences: Counter) -> Counter:
    """The sequences with each decision the teacher evidently took on a response perception
    missed or relabelled given the trigger that explains it: the teacher's next action is
    rare after the perceived (action, trigger, relation) and common after another trigger
    of the same action (the most common such; a miss when the perceived trigger is a
    timeout). Triggers only: the relation is the explaining context's. Read off counts."""
    table: dict[tuple, Counter] = defaultdict(Counter)
    for seq, n in sequences.items():
        for a, t, r, nxt in seq:
            table[(a, t, r)][nxt] += n
    totals = {k: sum(c.values()) for k, c in table.items()}
    coarse: dict[tuple, Counter] = defaultdict(Counter)    # (action, trigger): any relation
    for (a, t, r), c in table.items():
        coarse[(a, t)].update(c)

    def rare(a: str, t: str, r: str, nxt: str, explained: int) -> bool:
        """The action is rare after the context (after the trigger, whatever the relation,
        when the context itself was seen too seldom to tell), and rare beside the
        `explained` decisions of the context that explains it."""
        c = table[(a, t, r)] if totals[(a, t, r)] >= SUPPORT else coarse[(a, t)]
        n = sum(c.values())
        return n >= SUPPORT and c[nxt] / n <= UNEXPLAINED and c[nxt] <= MISSED * explained \
            and max(c.values()) > c[nxt]
    best: dict[tuple, tuple] = {}        # (action, next) -> the context that explains it most
    for (a, t, r), c in table.items():
        if totals[(a, t, r)] < SUPPORT:
            continue
        for nxt, k in c.items():
            share = k / totals[(a, t, r)]
            if share >= EXPLAINED:
                cand = (share, totals[(a, t, r)], t, r, k)
                if (a, nxt) not in best or cand > best[(a, nxt)]:
                    best[(a, nxt)] = cand
    if not best:
        return sequences
    out: Counter = Counter()
    for seq, n in sequences.items():
        steps = []
        for a, t, r, nxt in seq:
            fix = best.get((a, nxt))
            if fix is not None and (fix[2], fix[3]) != (t, r) and rare(a, t, r, nxt, fix[4]):
                t, r = fix[2], fix[3]
            steps.append((a, t, r, nxt))
        out[tuple(steps)] += n
    return out


def with_floors(perception, floors: dict):
    """The perception model (`tcg_bt.perception.PerceptionModel`, or None) with the fragment
    floors learned through perception (`through_perception`) set on its labels."""
    if floors and perception is not None:
        perception = dataclasses.replace(perception, labels={
            label: dataclasses.replace(p, floor=seconds(floors[label][0]),
                                       evidence=floors[label][1],
                                       onset_floors=tuple(
                                           seconds(floors.get((label, cls), (None,))[0])
                                           for cls in (DURING, AFTER)))
            if label in floors else p for label, p in perception.labels.items()})
    return perception
