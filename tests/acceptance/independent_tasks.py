"""An independent oracle: tasks a user would teach, written apart from `sim_humans.random_tasks`.

Each task is a protocol a person could describe in a sentence or two (a quiz with hints, a
handover, an exercise coach, a drinks menu, a storyteller that can be interrupted, a
metronome that counts on silence, a cleaning robot that must not disturb), with its ground
truth as a rule: `decide(state, action, reply)` gives the robot's next action (or END) from
what the person did after the action, how that reply lay in time against the action (the
Allen relation, coarsened as the task's author would say it: "while I speak", "after", "still
talking when I finish") and counters the rule keeps. People are drawn with a pace (reaction
time and speech length scale together, 3x within a population) and the teacher either waits
for a reply to end or acts once they judged it (the reply then ends after the robot moved on).

Every session is written in the authors' text format (`LABEL_k_s TIME`), read back with
`tcg_bt.read_demonstrations`, learned with `tcg_bt.learn` and replayed with
`tcg_bt.replay.replay_one`. Each decision of a session carries a *case*: the facts its rule
looked at. A held-out session is *learnable* when every case in it was demonstrated in the
training pool; a learnable session the replay does not reproduce is an error, reported with
the case where it parted.

`python -m tests.acceptance.independent_tasks [--seeds 0-59] [--demos 5,10,all]` prints the
rates and the failures by category.
"""
from __future__ import annotations

import math
import os
import random
import sys
import tempfile
import warnings
from collections import Counter
from dataclasses import dataclass, field
from typing import Callable

END = "END"

# ---------------------------------------------------------------------------- replies


@dataclass(frozen=True)
class Reply:
    """What the person did after one robot action: a label and when ("during": it began and
    ended while the robot acted; "across": it began while the robot acted and ended after;
    "after": it began once the robot had finished), or silence (label None)."""

    label: str | None
    when: str = "after"


SILENCE = Reply(None, "none")


def allen(rs: float, re_: float, s: float, e: float) -> str:
    """The Allen relation of the reply [rs, re_] to the action [s, e], written here from the
    definitions (no tcg_bt code): the coarse classes above are derived from it."""
    if re_ < s:
        return "b"
    if rs > e:
        return "bi"
    if rs < s:
        return "o" if re_ < e else "di"
    if re_ < e:
        return "d"
    return "oi"


WHEN_OF = {"d": "during", "oi": "across", "bi": "after", "o": "before", "di": "before"}


# ---------------------------------------------------------------------------- tasks


@dataclass
class Task:
    """A protocol: robot actions (label -> mean seconds), reply labels, the start action, the
    person (`reply`) and the rule (`decide`). Both get a mutable `state` dict per session."""

    name: str
    durations: dict[str, float]
    transitions: list[str]
    start: str
    reply: Callable[[random.Random, dict, str], Reply]
    decide: Callable[[dict, str, Reply], tuple[str, tuple]]
    wait: float = 3.0                 # the teacher's silence timeout after an action
    teacher_waits: bool = True        # wait for a reply to end, or act once judged
    reply_length: dict[str, float] = field(default_factory=dict)
    population: tuple[float, float] = (0.6, 1.8)
    # what the rule needs of the TCG's context: "holds" (L, T, R, K, H as learned can say
    # it), "counts one action" (the N-th of one action with others of its role group in
    # between: K counts the whole group), "counts replies" (K counts robot actions only)
    reach: str = "holds"
    run: Callable | None = None       # a session of its own kind (see `cleaner`)


def _pick(rng, weighted):
    total = sum(w for _, w in weighted)
    x = rng.random() * total
    for item, w in weighted:
        x -= w
        if x < 0:
            return item
    return weighted[-1][0]


def quiz(rng: random.Random) -> Task:
    """ASK; a CORRECT answer (any time) -> PRAISE; WRONG or silence -> HINT; after `hints`
    hints without a correct answer -> STOP. A WRONG answer while the robot still speaks is an
    interruption: the robot asks again (REPEAT) once per session."""
    hints = rng.randint(1, 4)
    interrupt = rng.random() < 0.5

    def reply(r, st, a):
        return _pick(r, [(Reply("CORRECT", r.choice(["during", "across", "after", "after"])), 0.35),
                         (Reply("WRONG", r.choice(["after", "after", "during", "across"])), 0.3),
                         (SILENCE, 0.35)])

    def decide(st, a, rep):
        if a in ("PRAISE", "STOP"):
            return END, (a,)
        if rep.label == "CORRECT":
            return "PRAISE", (a, "CORRECT")
        if interrupt and rep.label == "WRONG" and rep.when == "during" and not st.get("repeated"):
            st["repeated"] = True
            return "REPEAT", (a, "WRONG", "during", "first")
        st["hints"] = st.get("hints", 0) + 1
        if st["hints"] > hints:
            return "STOP", (a, rep.label, "hints", hints)
        return "HINT", (a, rep.label, rep.when if interrupt and rep.label else "", "hint",
                        st["hints"], st.get("repeated", False) and a == "REPEAT")

    return Task("quiz", {"ASK": 2.5, "HINT": 3.0, "REPEAT": 2.5, "PRAISE": 1.5, "STOP": 1.5},
                ["CORRECT", "WRONG"], "ASK", reply, decide, wait=rng.uniform(2.5, 4.0),
                teacher_waits=rng.random() < 0.7, reply_length={"CORRECT": 0.8, "WRONG": 0.9},
                # the interruption's REPEAT is no hint, but shares the hints' role group
                reach="counts one action" if interrupt else "holds")


def handover(rng: random.Random) -> Task:
    """OFFER; TAKE while the arm still moves -> HOLD (then RELEASE on the next take or
    silence); TAKE after -> RELEASE; silence -> OFFER again up to `repeats` times, then
    RETRACT; STOP (any time, rare) -> RETRACT."""
    repeats = rng.randint(1, 3)

    def reply(r, st, a):
        if a == "HOLD":
            return _pick(r, [(Reply("TAKE", "after"), 0.5), (SILENCE, 0.5)])
        return _pick(r, [(Reply("TAKE", r.choice(["during", "across", "after"])), 0.45),
                         (SILENCE, 0.45), (Reply("STOP", r.choice(["during", "after"])), 0.1)])

    def decide(st, a, rep):
        if a in ("RELEASE", "RETRACT"):
            return END, (a,)
        if rep.label == "STOP":
            return "RETRACT", (a, "STOP")
        if a == "HOLD":
            return "RELEASE", (a, rep.label)
        if rep.label == "TAKE":
            return ("HOLD", (a, "TAKE", "moving")) if rep.when != "after" else \
                ("RELEASE", (a, "TAKE", "after"))
        st["offers"] = st.get("offers", 1) + 1
        if st["offers"] > repeats + 1:
            return "RETRACT", (a, None, "offers", repeats)
        return "OFFER", (a, None, "offer", st["offers"])

    return Task("handover", {"OFFER": 2.0, "HOLD": 1.5, "RELEASE": 1.0, "RETRACT": 1.5},
                ["TAKE", "STOP"], "OFFER", reply, decide, wait=rng.uniform(2.0, 3.5),
                teacher_waits=rng.random() < 0.5, reply_length={"TAKE": 0.7, "STOP": 0.5})


def coach(rng: random.Random, count_replies: bool = False) -> Task:
    """SHOW, then CUE each repetition: a RAISE that begins while the robot speaks -> SLOWER,
    one after -> CUE; silence -> CUE again (at most `patience` silences in a row, then REST);
    PAIN anywhere (rare) -> ALERT. The set ends (DONE) at a raise after the `reps`-th CUE, or,
    `count_replies`, at the `reps`-th raise answered in time: the second counts responses,
    which no feature of the TCG's context (L, T, R, K, H) holds, so it is reported apart."""
    reps, patience = rng.randint(2, 5), rng.randint(1, 2)

    def reply(r, st, a):
        if a == "SLOWER":
            return _pick(r, [(Reply("RAISE", "after"), 0.7), (SILENCE, 0.3)])
        return _pick(r, [(Reply("RAISE", r.choice(["after", "after", "during", "across"])), 0.65),
                         (SILENCE, 0.3), (Reply("PAIN", r.choice(["during", "after"])), 0.05)])

    def decide(st, a, rep):
        if a in ("DONE", "ALERT", "REST"):
            return END, (a,)
        if a == "CUE":
            st["cues"] = st.get("cues", 0) + 1
        if rep.label == "PAIN":
            return "ALERT", (a, "PAIN")
        if rep.label is None:
            st["silent"] = st.get("silent", 0) + 1
            if st["silent"] > patience:
                return "REST", (a, None, "patience", patience)
            return "CUE", (a, None, "silent", st["silent"], st.get("cues", 0) if not count_replies else "")
        st["silent"] = 0
        if a == "SHOW":
            return "CUE", (a, "RAISE")
        if rep.when != "after" and a == "CUE":
            return "SLOWER", (a, "RAISE", "while speaking", st["cues"] if not count_replies else "")
        st["done"] = st.get("done", 0) + 1
        count = st["done"] if count_replies else st.get("cues", 0)
        if count >= reps:
            return "DONE", (a, "RAISE", "reps", reps, "replies" if count_replies else "cues")
        return "CUE", (a, "RAISE", "rep", count)

    return Task("replycount" if count_replies else "coach", {"SHOW": 3.0, "CUE": 2.0, "SLOWER": 2.0, "DONE": 1.5, "REST": 1.5,
                          "ALERT": 1.0}, ["RAISE", "PAIN"], "SHOW", reply, decide,
                wait=rng.uniform(2.5, 4.0), teacher_waits=True,
                reply_length={"RAISE": 1.2, "PAIN": 0.6},
                reach="counts replies" if count_replies else "counts one action")


def counting_coach(rng: random.Random) -> Task:
    return coach(rng, count_replies=True)


def menu(rng: random.Random) -> Task:
    """The same YES means different things after different offers: OFFER_TEA -YES-> POUR_TEA,
    -NO-> OFFER_COFFEE -YES-> POUR_COFFEE, -NO-> BYE; silence after an offer asks it again
    once (ASK_AGAIN), then is taken as NO."""

    def reply(r, st, a):
        return _pick(r, [(Reply("YES", r.choice(["after", "during", "across"])), 0.4),
                         (Reply("NO", r.choice(["after", "across"])), 0.4), (SILENCE, 0.2)])

    nxt = {"OFFER_TEA": ("POUR_TEA", "OFFER_COFFEE"), "OFFER_COFFEE": ("POUR_COFFEE", "BYE")}

    def decide(st, a, rep):
        if a in ("POUR_TEA", "POUR_COFFEE", "BYE"):
            return END, (a,)
        offer = st.get("offer", "OFFER_TEA") if a == "ASK_AGAIN" else a
        st["offer"] = offer
        if rep.label is None and a != "ASK_AGAIN":
            return "ASK_AGAIN", (a, None)
        yes, no = nxt[offer]
        return (yes if rep.label == "YES" else no), (a, offer, rep.label)

    return Task("menu", {"OFFER_TEA": 2.0, "OFFER_COFFEE": 2.0, "ASK_AGAIN": 1.5, "POUR_TEA": 3.0,
                         "POUR_COFFEE": 3.0, "BYE": 1.0}, ["YES", "NO"], "OFFER_TEA", reply,
                decide, wait=rng.uniform(2.0, 3.5), teacher_waits=rng.random() < 0.5,
                reply_length={"YES": 0.5, "NO": 0.5})


def story(rng: random.Random) -> Task:
    """TELL `chunks` chunks of a story. A COMMENT made and finished while the robot speaks is
    a nod: it goes on (TELL). One still going on when the robot finishes (across) means the
    person wants to talk: LISTEN, then TELL. A QUESTION (any time) -> ANSWER, then TELL.
    Silence -> TELL. After the last chunk -> BYE."""
    chunks = rng.randint(2, 5)

    def reply(r, st, a):
        if a in ("LISTEN", "ANSWER"):
            return SILENCE
        return _pick(r, [(Reply("COMMENT", r.choice(["during", "across"])), 0.35),
                         (Reply("QUESTION", r.choice(["after", "across"])), 0.15), (SILENCE, 0.5)])

    def decide(st, a, rep):
        if a == "BYE":
            return END, (a,)
        if a == "TELL":
            st["told"] = st.get("told", 0) + 1
            if rep.label == "QUESTION":
                return "ANSWER", (a, "QUESTION")
            if rep.label == "COMMENT" and rep.when == "across":
                return "LISTEN", (a, "COMMENT", "across")
        if st["told"] >= chunks:
            return "BYE", (a, "chunks", chunks)
        return "TELL", (a, rep.label, rep.when if rep.label else "", "told", st["told"])

    return Task("story", {"TELL": 4.0, "LISTEN": 2.0, "ANSWER": 2.5, "BYE": 1.0},
                ["COMMENT", "QUESTION"], "TELL", reply, decide, wait=rng.uniform(1.5, 2.5),
                teacher_waits=True, reply_length={"COMMENT": 1.0, "QUESTION": 1.2},
                reach="counts one action")


def metronome(rng: random.Random) -> Task:
    """BEAT `beats` times, each beat ending by the teacher's pause (a timeout edge BEAT->BEAT, as
    in the paper's Fig. 2), then REST; FASTER (rare) -> QUICK_BEAT for the rest; STOP -> REST."""
    beats = rng.randint(3, 12)

    def reply(r, st, a):
        return _pick(r, [(SILENCE, 0.88), (Reply("STOP", "after"), 0.04),
                         (Reply("FASTER", r.choice(["during", "after"])), 0.08)])

    def decide(st, a, rep):
        if a == "REST":
            return END, (a,)
        st["beats"] = st.get("beats", 0) + 1
        if rep.label == "STOP":
            return "REST", (a, "STOP")
        if rep.label == "FASTER":
            st["fast"] = True
        if st["beats"] >= beats:
            return "REST", (a, "beats", beats)
        return ("QUICK_BEAT" if st.get("fast") else "BEAT"), (a, rep.label, "beat", st["beats"])

    return Task("metronome", {"BEAT": 1.0, "QUICK_BEAT": 0.7, "REST": 1.0}, ["STOP", "FASTER"],
                "BEAT", reply, decide, wait=rng.uniform(0.8, 1.5), teacher_waits=True,
                reply_length={"STOP": 0.5, "FASTER": 0.6})


def cleaner(rng: random.Random) -> Task:
    """Parallel work, as the paper's packaging: the robot WIPEs a table `wipes` times while
    a person WORKs at it now and then, long stretches that begin while the robot wipes and
    may go on through the robot's next actions. After a WIPE or a PAUSE: if the person is
    still working when the robot finishes (a WORK begun now or before, not yet ended), it
    PAUSEs; else it WIPEs again; after the last wipe it is DONE. The teacher acts at once
    (never waits for a WORK to end): the decision reads the relation of the latest WORK to
    the action (`oi`/`di` still going on, `d`/`o` ended during it, `b` before it)."""
    wipes = rng.randint(2, 6)
    task = Task("cleaner", {"WIPE": 2.5, "PAUSE": 2.0, "DONE": 1.0}, ["WORK"], "WIPE",
                reply=lambda r, st, a: SILENCE, decide=lambda st, a, rep: (END, ()),
                wait=rng.uniform(0.3, 0.6), teacher_waits=False,
                reply_length={"WORK": 4.0}, reach="counts one action")

    def run(task, rng, name, max_actions, pace_scale):
        pace = rng.uniform(*task.population) * pace_scale
        t, action, done = 0.0, "WIPE", 0
        work: tuple[float, float] | None = None       # the latest WORK
        lines, actions, cases, replies = [], [], [], []
        for _ in range(max_actions):
            d = task.durations[action] * rng.uniform(0.85, 1.15)
            s, e = t, t + d
            lines.append((action, s, e))
            actions.append(action)
            rep = SILENCE
            going = work is not None and work[1] > s
            if action != "DONE" and not going and rng.random() < 0.55:
                ws = rng.uniform(s + 0.3, e - 0.6)
                length = task.reply_length["WORK"] * pace * rng.uniform(0.5, 1.5)
                we = ws + length
                if abs(we - e) < 0.3:                 # no end point within a tolerance's reach
                    we = e + 0.3 if we >= e else e - 0.3
                work = (ws, we)
                lines.append(("WORK", ws, we))
                rep = Reply("WORK", WHEN_OF[allen(ws, we, s, e)])
            replies.append(rep)
            if action == "DONE":
                cases.append(("cleaner", "DONE", "reply", None))
                break
            if work is not None and abs(work[1] - e) < 0.3:    # began before: keep clear too
                work = (work[0], e + 0.3 if work[1] >= e else e - 0.3)
                lines = [ln if ln[0] != "WORK" or ln[1] != work[0] else ("WORK", work[0], work[1])
                         for ln in lines]
            if action == "WIPE":
                done += 1
            still = work is not None and work[0] < e < work[1]
            rel = "none" if work is None else WHEN_OF.get(allen(work[0], work[1], s, e), "ended")
            if action == "WIPE" and done >= wipes:
                nxt, case = "DONE", ("WIPE", "wipes", wipes, still)
            else:
                nxt = "PAUSE" if still else "WIPE"
                case = (action, "working" if still else "free", rel, done if action == "WIPE" else "")
            cases.append(("cleaner",) + case + ("reply", rep.label))
            t, action = e + rng.uniform(0.3, 0.6), nxt
        return Session(name, lines, actions, cases, replies)

    task.run = run
    return task


REACH = ("holds", "counts one action", "counts replies")
FAMILIES = [quiz, handover, coach, menu, story, metronome, counting_coach, cleaner]


def draw(seed: int) -> Task:
    """Task `seed`: a family (in turn) with parameters and action lengths of its own."""
    rng = random.Random(1000003 * seed + 17)
    task = FAMILIES[seed % len(FAMILIES)](rng)
    scale = rng.uniform(0.7, 1.4)
    task.durations = {a: d * scale for a, d in task.durations.items()}
    lo = rng.uniform(0.5, 0.8)
    task.population = (lo, lo * 3)
    task.name = f"{task.name}{seed}"
    return task


# ---------------------------------------------------------------------------- sessions


@dataclass
class Session:
    name: str
    lines: list[tuple[str, float, float]]      # (label, start, end), robot and replies
    actions: list[str]
    cases: list[tuple]                          # the case of each decision, in order
    replies: list[Reply] = field(default_factory=list)   # what the person did after each


def simulate(task: Task, rng: random.Random, name: str, max_actions: int = 40,
             pace_scale: float = 1.0) -> Session:
    """One session: the teacher runs the protocol with one person of the population (its
    pace scaled by `pace_scale`: a person quicker or slower than any in training)."""
    if task.run is not None:
        return task.run(task, rng, name, max_actions, pace_scale)
    pace = rng.uniform(*task.population) * pace_scale
    state: dict = {}
    t, action = 0.0, task.start
    lines, actions, cases, replies = [], [], [], []
    for _ in range(max_actions):
        d = task.durations[action] * rng.uniform(0.85, 1.15)
        s, e = t, t + d
        lines.append((action, s, e))
        actions.append(action)
        rep = task.reply(rng, state, action) if task.durations else SILENCE
        nxt, _ = task.decide(dict(state), action, rep)
        if nxt == END:                     # the person does not answer a terminal action
            rep = SILENCE
        if rep.label is None:
            decided = e + task.wait * rng.uniform(0.97, 1.03)
        else:
            length = task.reply_length.get(rep.label, 0.8) * pace * rng.uniform(0.8, 1.2)
            if rep.when == "during":
                length = min(length, 0.5 * d)
                rs = rng.uniform(s + 0.25 * d, e - length - 0.2)
            elif rep.when == "across":
                rs = e - rng.uniform(0.25, min(0.6, 0.5 * d))
                length = max(length, e - rs + 0.3)
            else:
                rs = e + min(0.25 + 0.5 * pace * rng.uniform(0.5, 1.0), 0.55 * task.wait)
            re_ = rs + length
            assert WHEN_OF[allen(rs, re_, s, e)] == rep.when
            lines.append((rep.label, rs, re_))
            judged = re_ if task.teacher_waits else max(e, rs + 0.4)
            decided = max(e, judged) + rng.uniform(0.2, 0.5)
        nxt, case = task.decide(state, action, rep)
        # the case: the rule's branch and what it read, and always which reply it was (a
        # rule that ends at a count whatever the reply was demonstrated only with silence
        # does not teach what a reply there means)
        cases.append((task.name.rstrip("0123456789"),) + case + ("reply", rep.label))
        replies.append(rep)
        if nxt == END:
            break
        t, action = decided, nxt
    return Session(name, lines, actions, cases, replies)


def text_of(session: Session) -> str:
    """The session in the authors' text format."""
    count: Counter = Counter()
    out = []
    for label, s, e in session.lines:
        k = count[label]
        count[label] += 1
        out.append((s, f"{label}_{k}_s {s:.3f}"))
        out.append((e, f"{label}_{k}_e {e:.3f}"))
    return "\n".join(line for _, line in sorted(out, key=lambda x: x[0])) + "\n"


def check(session: Session, demo) -> list[str]:
    """What the file read back says against what the rule read: the robot's actions, and
    each reply's label and timing class, re-derived from the file's times (the reply of an
    action is the one that began after it began and before the next began)."""
    problems = []
    robot = demo.robot_actions
    if [a.label for a in robot] != session.actions:
        problems.append(f"{demo.name}: actions {[a.label for a in robot]} != {session.actions}")
    for i, (a, rep) in enumerate(zip(robot, session.replies)):
        nxt = robot[i + 1].start if i + 1 < len(robot) else math.inf
        mine = [r for r in demo.transitions if a.start < r.start < nxt]
        if rep.label is None:
            if mine:
                problems.append(f"{demo.name}: a reply after silent action {i}")
            continue
        if len(mine) != 1 or mine[0].label != rep.label or \
                WHEN_OF[allen(mine[0].start, mine[0].end, a.start, a.end)] != rep.when:
            problems.append(f"{demo.name}: action {i}: {mine} is not {rep}")
    return problems


def pools(task: Task, seed: int, n_train: int, n_held: int, held_pace: float = 1.0
          ) -> tuple[list[Session], list[Session]]:
    rng = random.Random(seed * 7919 + 5)
    train = [simulate(task, rng, f"train_{i:03d}") for i in range(n_train)]
    held = [simulate(task, rng, f"held_{i:03d}", pace_scale=held_pace) for i in range(n_held)]
    return train, held


def write_read(task: Task, sessions: list[Session], folder: str):
    """Write each session as a text file and read them back as tcg-bt does."""
    import tcg_bt

    os.makedirs(folder, exist_ok=True)
    for s in sessions:
        with open(os.path.join(folder, s.name + ".txt"), "w") as f:
            f.write(text_of(s))
    demos, _ = tcg_bt.read_demonstrations([folder], task.transitions)
    by_name = {d.name: d for d in demos}
    return [by_name[s.name] for s in sessions]


# ---------------------------------------------------------------------------- judging


def full_contexts(model, demo) -> list[tuple[tuple, str]]:
    """(the whole context L, T, R, K, H, the recorded next action) of each recorded decision,
    as the learned model's groups count K: what the formalism could know at best. A failure
    whose context led to different actions in training is beyond the formalism, not the
    learner's."""
    from tcg_bt.context import Span, context, step_token
    from tcg_bt.model import listens_for

    tol = model.tolerance
    robot = [Span(a.label, a.start, a.end) for a in demo.robot_actions]
    obs = [Span(a.label, a.start, a.end) for a in demo.transitions]
    occurrence: Counter = Counter()
    previous, out = "START", []
    for i, a in enumerate(robot):
        node = model.nodes.get(a.label)
        if node is None:
            break
        occurrence[node.group] += 1
        before = robot[i + 1].start - tol if i + 1 < len(robot) else math.inf
        ctx = context(a, occurrence[node.group], previous, obs, before, tol, model.relations,
                      valid=listens_for(model).get(a.label, frozenset()).__contains__)
        out.append((tuple(ctx[f] for f in "LTRKH"), robot[i + 1].label if i + 1 < len(robot) else END))
        previous = step_token(a.label, ctx["T"])
    return out


@dataclass
class Outcome:
    task: str
    demos: int
    held: int = 0
    learnable: int = 0
    reproduced: int = 0
    failures: list = field(default_factory=list)     # (session, case at the parting, produced)
    unseen: Counter = field(default_factory=Counter)  # fallback behaviour on unseen cases
    reach: str = "holds"
    problems: list = field(default_factory=list)     # files that do not say what the rule read
    perception_differs: list = field(default_factory=list)   # clean sessions it changes


def judge(seed: int, demos: list[int | None], n_train: int = 80, n_held: int = 30,
          workdir: str | None = None, held_pace: float = 1.0) -> list[Outcome]:
    import tcg_bt
    from tcg_bt.policy import PolicySelector
    from tcg_bt.replay import replay_one

    task = draw(seed)
    train, held = pools(task, seed, n_train, n_held, held_pace)
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        train_demos = write_read(task, train, os.path.join(tmp, "train"))
        held_demos = write_read(task, held, os.path.join(tmp, "held"))
    out = []
    for n in demos:
        k = len(train) if n is None else n
        seen = {c for s in train[:k] for c in s.cases}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = tcg_bt.learn(train_demos[:k], task.transitions)
        res = Outcome(task.name, k, reach=task.reach)
        res.problems = [p for s, d in zip(train + held, train_demos + held_demos)
                        for p in check(s, d)]
        targets: dict = {}
        for d in train_demos[:k]:
            for key, target in full_contexts(model, d):
                targets.setdefault(key, set()).add(target)
        for s, d in zip(held, held_demos):
            res.held += 1
            r = replay_one(model, d)
            off = replay_one(model, d, selector=PolicySelector(model, perception=False))
            if (off.produced, off.outcome) != (r.produced, r.outcome):
                res.perception_differs.append(s.name)
            ok = r.match
            part = next((i for i, (a, b) in enumerate(zip(r.produced, s.actions)) if a != b),
                        min(len(r.produced), len(s.actions)))
            # the decision that parted is the one after action part-1
            case = s.cases[part - 1] if 0 < part <= len(s.cases) else ("end",)
            if all(c in seen for c in s.cases):
                res.learnable += 1
                res.reproduced += ok
                if not ok:
                    ctxs = full_contexts(model, d)
                    key, want = ctxs[part - 1] if 0 < part <= len(ctxs) else (None, None)
                    seen_as = targets.get(key, set())
                    beyond = ("beyond the context" if seen_as - {want} else
                              "new context" if not seen_as else "SEEN CONTEXT")
                    res.failures.append((s.name, case, r.produced, s.actions, r.reason, beyond))
            else:
                # the fallback: what the policy did at the first decision never demonstrated
                i = next(j for j, c in enumerate(s.cases) if c not in seen)
                if part < i + 1 and not ok:
                    how = "parted before it"        # (an earlier, learnable decision)
                else:
                    want = s.actions[i + 1] if i + 1 < len(s.actions) else END
                    got = r.produced[i + 1] if i + 1 < len(r.produced) else \
                        (END if r.outcome == "success" else r.outcome)
                    how = ("as the rule" if got == want else
                           "ended early" if got == END else
                           "went on" if want == END else f"another action")
                    if not ok and r.outcome != "success":
                        how += f", then {r.outcome}"
                res.unseen[how] += 1
        out.append(res)
    return out


def parse_seeds(text: str) -> list[int]:
    seeds = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        seeds += list(range(int(a), int(b) + 1)) if b else [int(a)]
    return seeds


def main(argv=None) -> int:
    import argparse

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="0-59")
    p.add_argument("--demos", default="5,10,all")
    p.add_argument("--held", type=int, default=30)
    p.add_argument("--held-pace", type=float, default=1.0,
                   help="the held-out people's pace against the training population's")
    p.add_argument("-v", "--verbose", action="store_true")
    a = p.parse_args(argv)
    demos = [None if x == "all" else int(x) for x in a.demos.split(",")]
    totals = {(n, c): [0, 0, 0] for n in demos for c in REACH}
    fails: dict = {key: Counter() for key in totals}
    unseen: dict = {n: Counter() for n in demos}
    family: dict = {}
    differs: Counter = Counter()
    for seed in parse_seeds(a.seeds):
        for n, o in zip(demos, judge(seed, demos, n_held=a.held, held_pace=a.held_pace)):
            key = (n, o.reach)
            t = totals[key]
            t[0] += o.held
            t[1] += o.learnable
            t[2] += o.reproduced
            unseen[n].update(o.unseen)
            differs[n] += len(o.perception_differs)
            f = family.setdefault((n, o.task.rstrip("0123456789")), [0, 0])
            f[0] += o.learnable
            f[1] += o.reproduced
            for name, case, prod, rec, reason, beyond in o.failures:
                fails[key][(beyond,) + case[:3]] += 1
                if a.verbose:
                    print(f"  seed {seed} {o.task} demos {o.demos} {name}: {case} "
                          f"{beyond}\n"
                          f"     recorded {rec}\n     produced {prod}  ({reason})")
    for n in demos:
        print(f"demos {n or 'all'} by task: " + ", ".join(
            f"{name} {ok}/{learnable}" for (m, name), (learnable, ok) in sorted(family.items(), key=str)
            if m == n))
    for (n, c), (held, learnable, ok) in totals.items():
        if not held:
            continue
        rate = ok / learnable if learnable else math.nan
        what = f"rules the context {c}" if c == "holds" else f"rules that {c}"
        print(f"demos {n or 'all'}, {what}: held-out {held}, learnable {learnable}, "
              f"reproduced {ok} ({100 * rate:.1f} %)")
        for case, k in fails[(n, c)].most_common(12):
            print(f"    {k:4d}  {case}")
        if c == REACH[-1]:
            print(f"    not learnable: at the first decision never demonstrated the policy "
                  f"did {dict(unseen[n].most_common())}")
            print(f"    perception model on and off differ on {differs[n]} clean sessions")
    return 0


if __name__ == "__main__":
    sys.exit(main())
