"""`tcg-bt experiments --generated N`: the policy against random protocols (issue 20).

Each of N tasks drawn by `sim_humans.random_tasks` (seeds 0..N-1) is learned from 5, 10
and all of its training pool, and its held-out sessions are replayed closed-loop. What
counts is the share of *learnable* held-out sessions reproduced (every step seen in
training: `random_tasks.learnable`), with the rules a correct policy keeps on clean input:
no decision the graph forbids, none while a response the node waits for is still going on,
the same actions with the perception model on and off, after renaming every label, and
through a behaviour tree ticked at 10 and 100 Hz (these last two on the first tasks only:
they learn and tick again). `closed_loop` plays new people live against the robot (they
answer the actions it takes, when it takes them) and judges every decision by the task's
rules, learnable or not: what a user meets on the robot.
"""
from __future__ import annotations

import heapq
import math
import random
import warnings
from dataclasses import asdict, dataclass, field
from typing import Callable

SIZES = (5, 10, None)       # None: the whole pool
POOL = 80
HELD = 40
CHECKED = 10                # tasks on which renaming and the tick rates are checked
LIVE = 20                   # sessions per task with live people (`closed_loop`)


@dataclass
class GeneratedRow:
    size: str
    tasks: int = 0
    heldout: int = 0
    learnable: int = 0
    reproduced: int = 0
    forbidden: int = 0              # decisions the graph does not allow
    during_response: int = 0        # decisions while a waited-for response was going on
    perception_differs: int = 0     # clean sessions whose actions change with the filter
    live: int = 0                   # sessions with live people (`closed_loop`)
    live_correct: int = 0           # ... in which every decision followed the task's rules
    failures: list = field(default_factory=list)

    @property
    def rate(self) -> float:
        return self.reproduced / self.learnable if self.learnable else 1.0

    def to_dict(self) -> dict:
        return {**asdict(self), "rate": round(self.rate, 4)}


@dataclass
class GeneratedReport:
    rows: list[GeneratedRow]
    renamed_checked: int = 0
    renamed_differs: int = 0
    ticked_checked: int = 0
    ticked_differs: int = 0

    def to_dict(self) -> dict:
        return {"rows": [r.to_dict() for r in self.rows],
                "renaming": {"sessions": self.renamed_checked, "differ": self.renamed_differs},
                "tick_rates": {"sessions": self.ticked_checked, "differ": self.ticked_differs}}


def _learn(demos, transitions):
    from ..learning import learn
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return learn(demos, transitions)


def violations(model, sel) -> tuple[int, int]:
    """(decisions the graph forbids, decisions taken while a response the node waits for
    was still going on) of a finished `PolicySelector` session."""
    forbidden = during = 0
    tol = model.tolerance
    actions = sel.actions
    offset = len(sel.decisions) - 1 - len(actions)
    for i, d in enumerate(sel.decisions[1:]):
        if d.fallback or d.origin is None:
            continue
        if d.label not in model.allowed(d.origin, d.context.get("T", "TIMEOUT")):
            forbidden += 1
        j = i - offset if offset > 0 else i
        if not 0 <= j < len(actions) or actions[j][0] != d.origin:
            continue
        label, start, end = actions[j]
        node = model.nodes[label]
        if not node.waits:
            continue
        own = model.triggers.get(label, ())
        for o in sel.observations:
            if o.label in own and start - tol <= o.start < d.time - tol \
                    and (o.end is None or o.end > d.time + 1e-9) \
                    and d.time < max(end or o.start, o.start) + node.timeout + sel.max_wait - 1e-6:
                during += 1
                break
    return forbidden, during


def run_generated(n: int, seed: int = 0, progress: Callable[[int, int], None] | None = None,
                  checked: int = CHECKED) -> GeneratedReport:
    from sim_humans import random_tasks as rt
    from ..policy import PolicySelector
    from ..replay import replay_one
    rows = {size: GeneratedRow("all" if size is None else str(size)) for size in SIZES}
    report = GeneratedReport(list(rows.values()))
    for k in range(n):
        if progress:
            progress(k, n)
        task = rt.draw_task(seed + k)
        pool = rt.generate(task, POOL, 1)
        held = rt.heldout(task, HELD, 2)
        for size, row in rows.items():
            train = pool if size is None else pool[:size]
            model = _learn([r.demo for r in train], task.transitions)
            row.tasks += 1
            row.heldout += len(held)
            for r, ok in zip(held, rt.learnable(train, held)):
                sel = PolicySelector(model)
                res = replay_one(model, r.demo, selector=sel)
                f, dr = violations(model, sel)
                row.forbidden += f
                row.during_response += dr
                off = replay_one(model, r.demo, selector=PolicySelector(model, perception=False))
                row.perception_differs += (off.produced, off.outcome) != (res.produced, res.outcome)
                if ok:
                    row.learnable += 1
                    row.reproduced += res.match
                    if not res.match and len(row.failures) < 50:
                        row.failures.append({"task": task.name, "session": r.demo.name,
                                             "reason": res.reason})
            rng = random.Random(f"{task.seed}:live")
            for _ in range(LIVE):
                row.live += 1
                row.live_correct += closed_loop(task, model, rng) is None
        if k < checked:
            _check_renaming(task, report)
            _check_ticks(task, pool, held, report)
    if progress:
        progress(n, n)
    return report


def closed_loop(task, model, rng: random.Random, perception: bool = True,
                horizon: float = 600.0) -> str | None:
    """One session with a new person of `task` answering the robot live (event-driven, on
    simulated time): None when every decision follows the task's rules, else why not."""
    from sim_humans import random_tasks as rt
    from ..demonstrations import Action
    from ..observation import Observation
    from ..policy import PolicySelector
    sel = PolicySelector(model, perception=perception)
    person = rt.Person.draw(task, rng)
    events: list = []
    robot: list = []
    heard: list = []
    state = {"seq": 0, "loops": 0, "turn": 0}

    def push(t, kind, payload):
        heapq.heappush(events, (t, state["seq"], kind, payload))
        state["seq"] += 1

    def begin(label: str, t: float) -> None:
        dur = max(1.2, rng.gauss(task.durations.get(label, 2.0), 0.1))
        a = Action(label, t, t + dur)
        robot.append(a)
        state["loops"] += label in task.loops
        push(a.end, "end", label)
        if label not in task.terminals:
            for i, r in enumerate(person.respond(task, a, state["turn"], rng)):
                heard.append(r)
                push(r.start, "obs", (r.label, r.start, None, None, (state["turn"], i)))
                push(r.end, "obs", (r.label, r.start, r.end, None, (state["turn"], i)))

    begin(sel.start(0.0).action, 0.0)
    t = 0.0
    while not sel.ended and t < horizon:
        deadline = sel.deadline
        if deadline is not None and deadline <= (events[0][0] if events else math.inf):
            t = max(t, deadline)
            a = robot[-1]
            d = sel.step(t)
            if d is None:
                continue
            if a.label in task.terminals:
                return None if d.action is None else f"{d.action} after the terminal {a.label}"
            seen = [rt.Seen(r.label, r.start, r.end if r.end <= t else math.inf)
                    for r in heard if r.start < t]
            want, step = rt.decide(task, a, state["loops"], seen)
            if d.action != want:
                return f"after {a.label} ({step}): {d.label}, the rules say {want}"
            state["turn"] += 1
            begin(d.action, t)
            continue
        if not events:
            return "stalled"
        t, _, kind, payload = heapq.heappop(events)
        if kind == "end":
            sel.action_ended(payload, t)
        else:
            sel.observe(Observation(*payload))
    return None if sel.ended else "cut"


def _check_renaming(task, report: GeneratedReport) -> None:
    from sim_humans import random_tasks as rt
    from ..replay import replay_one
    names = sorted(task.actions + task.transitions, reverse=True)
    mapping = {a: f"R{i:02d}{a[::-1]}" for i, a in enumerate(names)}
    renamed = task.renamed(mapping)
    pairs = []
    for t in (task, renamed):
        pool, held = rt.generate(t, POOL, 1), rt.heldout(t, HELD // 2, 2)
        pairs.append((_learn([r.demo for r in pool], t.transitions), held))
    (m, held), (rm, rheld) = pairs
    for a, b in zip(held, rheld):
        report.renamed_checked += 1
        x, y = replay_one(m, a.demo), replay_one(rm, b.demo)
        report.renamed_differs += [mapping[p] for p in x.produced] != y.produced


def _check_ticks(task, pool, held, report: GeneratedReport) -> None:
    from ..bt.replay_tree import replay_tree
    model = _learn([r.demo for r in pool], task.transitions)
    for r in held[:HELD // 4]:
        report.ticked_checked += 1
        a, b = replay_tree(model, r.demo, hz=10), replay_tree(model, r.demo, hz=100)
        report.ticked_differs += a.produced != b.produced


def format_report(report: GeneratedReport) -> str:
    lines = ["generated tasks (sim_humans.random_tasks): learnable held-out sessions reproduced",
             f"{'demos':>6} {'tasks':>6} {'held-out':>9} {'learnable':>10} {'reproduced':>11} "
             f"{'rate':>7} {'forbidden':>10} {'during':>7} {'perception':>11} {'live':>13}"]
    for r in report.rows:
        live = f"{r.live_correct}/{r.live}"
        lines.append(f"{r.size:>6} {r.tasks:>6} {r.heldout:>9} {r.learnable:>10} "
                     f"{r.reproduced:>11} {100 * r.rate:6.1f}% {r.forbidden:>10} "
                     f"{r.during_response:>7} {r.perception_differs:>11} {live:>13}")
    lines.append("live: sessions with new people answering the robot live in which every "
                 "decision followed the task's rules (learnable or not)")
    lines.append(f"renaming every label: {report.renamed_differs} of {report.renamed_checked} "
                 f"sessions differ; 10 Hz vs 100 Hz trees: {report.ticked_differs} of "
                 f"{report.ticked_checked} differ")
    return "\n".join(lines)
