"""Random interaction protocols with their ground truth: the oracle for tasks nobody here wrote.

The paper's tasks are three points in a large space; a policy tuned on them can still be
wrong on a fourth. `draw_task(seed)` draws a protocol of the kind a user brings:

- 3-8 robot actions: one *start* action, *loop* actions that may repeat (reminders,
  cues), and terminal ones (a success, a give-up, and an alert when there is a safety
  response); 1-4 response labels, and silence;
- rules, shared by the loop actions (the start action may have its own), that depend on
  the trigger (which response, or silence), on its timing against the action (one
  end-point comparison: the response's start or its end against the action's end), on
  counting (the k-th loop action: thresholds 1-5, and a limit after which the robot gives
  up), on a response during another response (the latest one decides) and on rare
  responses (a safety label seen in few sessions, which ends the session from anywhere);
- people whose pace (reaction time and response length) varies 3x within a population,
  robots that speak faster or slower, teachers who wait for a response to end or act once
  they have judged it (so a response may end after the robot has moved on).

`TaskSession.run` simulates one session closed-loop: the teacher applies the rules to what
it has seen when it decides, exactly as a correct demonstrator would. `check` re-derives
every decision of a recorded demonstration from its times alone and says where it breaks
a rule. `steps` names the rule each decision applied (`role:branch`), so `learnable`
tells which held-out sessions a training pool can teach: every step seen in training for
that role (the start action, or the loop actions, which share their rules; silence for
that action itself, as a node never seen timing out has no learned window).
"""
from __future__ import annotations

import math
import random
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from tcg_bt.demonstrations import Action, Demonstration, format_text, reindex
from tcg_bt.intervals import relation

WORDS = ("ASK", "CUE", "SHOW", "WAVE", "NOD", "POINT", "SMILE", "HINT", "TELL", "WAIT", "REST",
         "CHEER", "STOP", "HELP", "GUIDE", "MODEL", "TAP", "LIFT", "TURN", "PRAISE", "CALM",
         "RESET", "SLOW", "FAST", "CHECK", "GREET", "THANK", "BYE", "ALERT", "DONE", "QUIT",
         "PAUSE", "REPEAT", "OFFER", "GIVE", "TAKE", "HOLD", "DROP", "MARK", "LOOK")
RESPONSE_WORDS = ("YES", "NO", "RAISE", "PAIN", "TOUCH", "SPEAK", "POINTS", "REACH", "GRAB",
                  "SHAKE", "CLAP", "STAND", "SIT", "WASH", "RINSE", "DRY", "OUCH", "HUM")
SILENCE = "silence"
TOL = 0.05           # the learner's default tolerance; generated times keep clear of it
CLEAR = 0.15         # generated end points are at least this far from a deciding boundary


@dataclass(frozen=True)
class Rule:
    """What the teacher does after a response `label` (None: silence).

    kind ``fixed``: go to `then`; ``timing``: `then` when the response is *early* on the
    `comparison` (``se``: it began before the action ended; ``ee``: it ended before the
    action ended), else `other`; ``count``: `then` while the loop count is below
    `threshold`, else `other`.
    """

    label: str | None
    kind: str
    then: str
    other: str | None = None
    comparison: str | None = None
    threshold: int | None = None

    def to_dict(self) -> dict:
        out = {"response": self.label or SILENCE, "kind": self.kind, "then": self.then}
        if self.other is not None:
            out["otherwise"] = self.other
        if self.comparison:
            out["comparison"] = self.comparison
        if self.threshold is not None:
            out["threshold"] = self.threshold
        return out


@dataclass
class RandomTask:
    """A drawn protocol: its actions, responses, rules and the timing of its people."""

    seed: int
    start: str
    loops: tuple[str, ...]
    giveup: str
    success: str | None
    alert: str | None
    responses: tuple[str, ...]          # the common response labels
    safety: str | None                  # the rare one (ends the session with `alert`)
    rules: dict[tuple[str, str | None], Rule]     # (role, label or None) -> rule
    limit: int                          # after this many loop actions, a loop step gives up
    durations: dict[str, float]         # robot action -> mean duration (s)
    window: float                       # the teacher waits this long for a response to begin
    judge: tuple[float, float] | None   # None: waits for a response to end; else acts this
    #                                     long after it began (uniform range), maybe before
    safety_rate: float = 0.06           # share of sessions with the safety response
    name: str = ""

    @property
    def actions(self) -> tuple[str, ...]:
        return (self.start,) + self.loops + self.terminals

    @property
    def terminals(self) -> tuple[str, ...]:
        return tuple(t for t in (self.success, self.giveup, self.alert) if t is not None)

    @property
    def transitions(self) -> tuple[str, ...]:
        return self.responses + ((self.safety,) if self.safety else ())

    def role(self, action: str) -> str:
        return "start" if action == self.start else "loop"

    def rule(self, role: str, label: str | None) -> Rule:
        return self.rules.get((role, label)) or self.rules[("loop", label)]

    def describe(self) -> dict:
        """The protocol as plain data (written beside a generated set as `protocol.yaml`)."""
        return {"format": "tcg-bt-random-task/1", "seed": self.seed, "start": self.start,
                "loops": list(self.loops), "terminals": list(self.terminals),
                "giveup": self.giveup, "success": self.success, "alert": self.alert,
                "responses": list(self.responses), "safety": self.safety,
                "limit": self.limit, "window": self.window,
                "teacher": "waits for a response to end" if self.judge is None
                else f"acts {self.judge[0]:.2f}-{self.judge[1]:.2f} s after a response began",
                "durations": dict(self.durations),
                "rules": [dict(role=role, **r.to_dict()) for (role, _), r in
                          sorted(self.rules.items(), key=lambda kv: (kv[0][0], kv[0][1] or ""))]}

    def renamed(self, mapping: dict[str, str]) -> "RandomTask":
        """The same protocol with every label renamed (`mapping`: old -> new)."""
        m = lambda x: None if x is None else mapping.get(x, x)
        rules = {(role, m(lab)): Rule(m(r.label), r.kind, m(r.then), m(r.other), r.comparison,
                                      r.threshold) for (role, lab), r in self.rules.items()}
        return RandomTask(self.seed, m(self.start), tuple(map(m, self.loops)), m(self.giveup),
                          m(self.success), m(self.alert), tuple(map(m, self.responses)),
                          m(self.safety), rules, self.limit,
                          {m(a): d for a, d in self.durations.items()}, self.window, self.judge,
                          self.safety_rate, self.name)


def draw_task(seed: int) -> RandomTask:
    """A random protocol; the same seed gives the same protocol."""
    rng = random.Random(f"random-task:{seed}")
    n_actions = rng.randint(3, 8)
    n_responses = rng.randint(1, 4)
    safety = n_responses >= 2 and rng.random() < 0.6
    success = rng.random() < 0.85
    n_terminals = 1 + success + safety
    while n_actions - 1 - n_terminals < 1:       # at least one loop action
        n_actions += 1
    names = rng.sample(WORDS, n_actions)
    rnames = rng.sample(RESPONSE_WORDS, n_responses)
    start, *rest = names
    giveup = rest.pop()
    success_name = rest.pop() if success else None
    alert = rest.pop() if safety else None
    loops = tuple(rest)
    safety_label = rnames.pop() if safety else None
    responses = tuple(rnames)
    limit = rng.randint(1, 5)
    targets = list(loops) + ([success_name] if success_name else [])

    def pick(exclude: str | None = None) -> str:
        pool = [t for t in targets if t != exclude] or targets
        return rng.choice(pool)

    rules: dict[tuple[str, str | None], Rule] = {}
    rules[("loop", None)] = Rule(None, "fixed", rng.choice(loops))
    if rng.random() < 0.3:
        rules[("start", None)] = Rule(None, "fixed", rng.choice(loops))
    for i, label in enumerate(responses):
        kind = rng.choices(("fixed", "timing", "count"), (0.4, 0.35, 0.25))[0]
        if kind == "fixed":
            then = success_name if (i == 0 and success_name) else pick()
            rules[("loop", label)] = Rule(label, "fixed", then)
        elif kind == "timing":
            a = pick()
            rules[("loop", label)] = Rule(label, "timing", a, pick(a), rng.choice(("se", "ee")))
        else:
            final = success_name or giveup
            rules[("loop", label)] = Rule(label, "count", rng.choice(loops), final,
                                          threshold=rng.randint(1, 5))
        if rng.random() < 0.25:      # the start action answers this response its own way
            rules[("start", label)] = Rule(label, "fixed", pick(rules[("loop", label)].then))
    if safety_label:
        rules[("loop", safety_label)] = Rule(safety_label, "fixed", alert)
    durations = {a: round(rng.uniform(1.5, 4.0), 2) for a in names}
    window = round(rng.uniform(2.5, 4.0), 2)
    judge = None if rng.random() < 0.7 else (0.3, round(rng.uniform(0.4, 0.9), 2))
    return RandomTask(seed, start, loops, giveup, success_name, alert, responses, safety_label,
                      rules, limit, durations, window, judge, name=f"random{seed}")


# --- deciding: the rules applied to what the teacher has seen --------------------------------

@dataclass(frozen=True)
class Seen:
    """A response as the teacher knows it at its decision (`end` inf: still going on)."""

    label: str
    start: float
    end: float


def decide(task: RandomTask, action: Action, loops_so_far: int, seen: Sequence[Seen]
           ) -> tuple[str, str]:
    """(next action, step name) after `action`: the rule of the latest response that began
    during or after it (silence when there is none), the count, the limit."""
    role = task.role(action.label)
    mine = [s for s in seen if s.start >= action.start - TOL]
    last = max(mine, key=lambda s: s.start) if mine else None
    label = last.label if last is not None else None
    rule = task.rule(role, label)
    branch = SILENCE if label is None else label
    nxt = rule.then
    if rule.kind == "timing":
        point = last.start if rule.comparison == "se" else last.end
        early = point < action.end
        nxt = rule.then if early else rule.other
        # the relation too: which end point decides can be told only from relations that
        # disagree on the others (an `oi` after only `d` and `bi` were seen is either)
        rel = relation((last.start, last.end), (action.start, action.end), TOL)
        branch += f"/{rule.comparison}:{'early' if early else 'late'}:{rel}"
    elif rule.kind == "count":
        below = loops_so_far < rule.threshold
        nxt = rule.then if below else rule.other
        branch += f"/count{'<' if below else '>='}{rule.threshold}"
    counted = rule.kind == "count"
    if nxt in task.loops and loops_so_far >= task.limit:
        nxt = task.giveup
        branch += f"/limit{task.limit}"
        counted = True
    if counted:     # where a count stands against a threshold is told only ordinally
        branch += f"#{loops_so_far}"
    # silence is learned per action: a node never seen timing out has no learned reason to
    # stop listening (the policy listens up to max_wait, then falls back)
    return nxt, f"{action.label if label is None else role}:{branch}"


# --- people ------------------------------------------------------------------------------

@dataclass
class Person:
    """One session's person: what they answer and how fast (pace scales every time)."""

    pace: float                         # 1/sqrt(3) .. sqrt(3): a 3x range
    weights: dict[str, float]           # response label or silence -> weight
    timing: dict[str, float]            # "during" | "overlap" | "after" -> weight
    delay: tuple[float, float]          # after the action's end, before an answer (x pace)
    length: tuple[float, float]         # response length (x pace)
    second: float = 0.12                # chance of a second response during the first
    safety_turn: int | None = None      # the turn at which the safety response comes

    @classmethod
    def draw(cls, task: RandomTask, rng: random.Random, pace: tuple[float, float] | None = None
             ) -> "Person":
        lo, hi = pace or (1 / math.sqrt(3), math.sqrt(3))
        weights = {lab: 0.15 + rng.random() for lab in task.responses}
        weights[SILENCE] = 0.1 + rng.random()
        timing = {k: 0.1 + rng.random() for k in ("during", "overlap", "after")}
        safety_turn = rng.randint(0, 5) if task.safety and rng.random() < task.safety_rate else None
        return cls(pace=math.exp(rng.uniform(math.log(lo), math.log(hi))), weights=weights,
                   timing=timing, delay=(0.15, rng.uniform(0.4, 0.9)),
                   length=(rng.uniform(0.35, 0.7), rng.uniform(0.9, 2.2)),
                   safety_turn=safety_turn)

    def respond(self, task: RandomTask, action: Action, turn: int, rng: random.Random
                ) -> list[Action]:
        """The person's responses to `action` (begun during it or after it)."""
        if self.safety_turn is not None and turn >= self.safety_turn:
            self.safety_turn = None
            first = self._one(task, action, rng, task.safety)
            return [first]
        labels = list(self.weights)
        label = rng.choices(labels, [self.weights[x] for x in labels])[0]
        if label == SILENCE:
            return []
        out = [self._one(task, action, rng, label)]
        first = out[0]
        others = [x for x in task.transitions if x != label]
        if others and first.end - first.start > 0.9 and rng.random() < self.second:
            # a second response, of another label, during the first: the latest one decides
            # (one label said twice at once is one response to a recogniser)
            other = rng.choice(others)
            s = rng.uniform(first.start + 0.3, first.end - 0.3)
            length = rng.uniform(0.3, 0.8) * self.pace
            out.append(Action(other, round(s, 3), round(s + length, 3), True))
        return out

    def _one(self, task: RandomTask, action: Action, rng: random.Random, label: str) -> Action:
        dur = action.end - action.start
        kinds = list(self.timing)
        kind = rng.choices(kinds, [self.timing[k] for k in kinds])[0]
        length = rng.uniform(*self.length) * self.pace
        if kind == "during" and dur >= 1.0:
            s = action.start + rng.uniform(0.1, 0.45) * dur
            e = min(s + length, action.end - CLEAR)
            if e - s < 0.25:
                s = max(action.start + 0.1, e - 0.25)
        elif kind == "overlap" and dur >= 1.0:
            s = action.start + rng.uniform(0.45, 0.85) * dur
            s = min(s, action.end - CLEAR)
            e = max(s + length, action.end + CLEAR)
        else:
            s = action.end + CLEAR + rng.uniform(*self.delay) * self.pace
            e = s + length
        return Action(label, round(s, 3), round(e, 3), True)


# --- one session ---------------------------------------------------------------------------

@dataclass
class Recorded:
    """A generated session: the demonstration and the step each decision applied."""

    demo: Demonstration
    steps: list[str] = field(default_factory=list)
    pace: float = 1.0


def run_session(task: RandomTask, rng: random.Random, name: str, person: Person | None = None,
                max_actions: int = 40) -> Recorded:
    """One demonstration, closed-loop: robot action, the person's responses, the teacher's
    decision by the rules at the time it decides."""
    person = person or Person.draw(task, rng)
    speed = rng.uniform(0.8, 1.25)
    actions: list[Action] = []
    responses: list[Action] = []
    steps: list[str] = []
    t, label, loops = 0.0, task.start, 0
    for turn in range(max_actions):
        dur = max(1.2, rng.gauss(task.durations[label] * speed, 0.1))
        a = Action(label, round(t, 3), round(t + dur, 3))
        actions.append(a)
        if label in task.loops:
            loops += 1
        if label in task.terminals:
            break
        heard = [r for r in person.respond(task, a, turn, rng) if r.start < a.end + task.window]
        responses.extend(heard)
        react = rng.uniform(0.3, 0.6)
        if not heard:
            t = a.end + task.window + rng.uniform(0.1, 0.3)
        elif task.judge is None:
            t = max([a.end] + [r.end for r in heard]) + react
        else:
            judged = [min(r.end, r.start + rng.uniform(*task.judge)) for r in heard]
            t = max([a.end] + judged) + react
        t = round(t, 3)
        seen = [Seen(r.label, r.start, r.end if r.end <= t else math.inf)
                for r in responses if r.start < t]
        label, step = decide(task, a, loops, seen)
        steps.append(step)
        # responses from before the last action that are still going on are kept: they are
        # what "ends after the robot has moved on" means
    else:
        raise RuntimeError(f"{name}: no terminal action after {max_actions} actions")
    demo = Demonstration(name, reindex(actions + responses))
    return Recorded(demo, steps, person.pace)


def check(task: RandomTask, demo: Demonstration) -> list[str]:
    """The steps of a recorded demonstration, re-derived from its times alone; raises
    ValueError naming the session and the action where a decision breaks the rules."""
    robot = demo.robot_actions
    responses = demo.transitions
    unknown = {a.label for a in robot} - set(task.actions)
    if unknown:
        raise ValueError(f"{demo.name}: robot actions {sorted(unknown)} are not the task's")
    steps, loops = [], 0
    for i, a in enumerate(robot):
        if a.label in task.loops:
            loops += 1
        if a.label in task.terminals:
            if i != len(robot) - 1:
                raise ValueError(f"{demo.name}: action {i} ({a.label}) is terminal but not last")
            return steps
        if i == len(robot) - 1:
            raise ValueError(f"{demo.name}: ends after {a.label}, which is not terminal")
        nxt = robot[i + 1]
        t = nxt.start
        seen = [Seen(r.label, r.start, r.end if r.end <= t else math.inf)
                for r in responses if r.start < t]
        for s in seen:    # a deciding end point too close to call is a bad draw
            for p in (s.start, s.end):
                if abs(p - a.end) < CLEAR - 1e-9 and s.start >= a.start - TOL:
                    raise ValueError(f"{demo.name}: {s.label} at {p:.3f} is within {CLEAR} s of "
                                     f"the end of action {i} ({a.label}, {a.end:.3f})")
        want, step = decide(task, a, loops, seen)
        if want != nxt.label:
            raise ValueError(f"{demo.name}: after action {i} ({a.label}) the rules give {want} "
                             f"({step}), the recording has {nxt.label}")
        steps.append(step)
    raise ValueError(f"{demo.name}: has no robot actions")


def generate(task: RandomTask, n: int, seed: int, prefix: str = "train",
             pace: tuple[float, float] | None = None) -> list[Recorded]:
    """`n` checked sessions of `task`; the same seed gives the same sessions."""
    rng = random.Random(f"{task.seed}:{seed}:{prefix}")
    out = []
    tries = 0
    while len(out) < n:
        tries += 1
        if tries > 20 * n + 100:
            raise RuntimeError(f"{task.name}: could not draw {n} clean sessions")
        person = Person.draw(task, rng, pace)
        rec = run_session(task, rng, f"{task.name}_{prefix}_{len(out):03d}", person)
        try:
            check(task, rec.demo)
        except ValueError:
            continue              # an end point too close to a boundary to call: draw again
        out.append(rec)
    return out


def _split_count(step: str) -> tuple[str, int | None]:
    base, _, k = step.partition("#")
    return base, int(k) if k else None


def learnable(train: Sequence[Recorded], heldout: Sequence[Recorded]) -> list[bool]:
    """Per held-out session: whether every step it takes was seen in `train` for its role.

    A counted step (a count rule or the limit, `#k`: the loop count) is seen when training
    showed the same branch at a count that pins the threshold for k: below a threshold at a
    count of k or more, at or above it (or at the limit) at k or less (K=1 below and K=4
    above leave a threshold of 2, 3 or 4: K=2 and K=3 are not taught)."""
    seen: dict[str, list[int | None]] = {}
    for r in train:
        for step in r.steps:
            base, k = _split_count(step)
            seen.setdefault(base, []).append(k)

    def taught(step: str) -> bool:
        base, k = _split_count(step)
        ks = seen.get(base)
        if not ks:
            return False
        if k is None:
            return True
        if "/limit" in base or "count>=" in base:
            return any(x is not None and x <= k for x in ks)
        return any(x is not None and x >= k for x in ks)

    return [all(taught(s) for s in r.steps) for r in heldout]


def heldout(task: RandomTask, n: int, seed: int, pace: tuple[float, float] | None = None
            ) -> list[Recorded]:
    """`n` held-out sessions that, between them, take every step the task's draws reach
    (sessions are drawn until each step met in the first 20 n draws is covered)."""
    pool = generate(task, 4 * n, seed, prefix="pool", pace=pace)
    chosen: list[Recorded] = []
    covered: set[str] = set()
    for r in sorted(pool, key=lambda r: -len(set(r.steps))):
        if len(chosen) < n and not set(r.steps) <= covered:
            chosen.append(r)
            covered |= set(r.steps)
    for r in pool:
        if len(chosen) >= n:
            break
        if r not in chosen:
            chosen.append(r)
    chosen.sort(key=lambda r: r.demo.name)
    for i, r in enumerate(chosen):
        r.demo.name = f"{task.name}_heldout_{i:03d}"
    return chosen


def write(task: RandomTask, train: Sequence[Recorded], held: Sequence[Recorded],
          out: str | Path) -> None:
    """OUT/train/*.txt, OUT/validation/*.txt and OUT/protocol.yaml (the rules, the
    transitions, and which held-out sessions the training pool can teach)."""
    import yaml
    out = Path(out)
    for sub, recs in (("train", train), ("validation", held)):
        (out / sub).mkdir(parents=True, exist_ok=True)
        for r in recs:
            (out / sub / f"{r.demo.name}.txt").write_text(format_text(r.demo))
    info = task.describe()
    info["transitions"] = list(task.transitions)
    info["learnable"] = {r.demo.name: ok for r, ok in zip(held, learnable(train, held))}
    (out / "protocol.yaml").write_text(yaml.safe_dump(info, sort_keys=False))
