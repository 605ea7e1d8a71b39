"""The teleoperating expert: runs each task's protocol in simulated time and records it.

Demonstrations are produced closed-loop: the operator starts a robot action, asks the
simulated human how it responds, and decides the next action from what it observed,
exactly as the rules of section V say (and, for the third task `handover`, the rules
in `sim_humans.receiver`). Every time is a simulated float (seconds), rounded to
milliseconds when an Action is made so files and memory agree.

`TASK_SPECS` is the one place that lists the tasks (labels, human, protocol, pattern);
`TASKS`, `ROBOT_LABELS` and `TRANSITIONS` are derived from it. `population="varied"`
(see `sim_humans.population`) draws a personality per session; the default population
makes exactly the draws it always made, so its sets stay byte-identical.
"""
from __future__ import annotations

import itertools
import random
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Iterable, Sequence

from tcg_bt.demonstrations import Action, Demonstration, format_text, format_yaml, reindex
# the tasks' vocabulary lives in tcg_bt.tasks; DEFAULT_DURATIONS: label -> (mean, sd) of a
# normal draw, clipped to min_duration
from tcg_bt.tasks import DEFAULT_DURATIONS, HANDOVER, OBJECT_NAMING, PACKAGING, PLACEMENTS

from .inspector import Inspector, InspectorConfig
from .participant import ANSWER_LABELS, Participant, ParticipantConfig
from .population import check_population, varied_session
from .receiver import OFFER, WAVE, Receiver, ReceiverConfig

HANDOVER_ROBOT = HANDOVER.actions


@dataclass
class OperatorConfig:
    """The operator's timing; (mean, sd) pairs are normal draws (sd 0 = no jitter)."""

    durations: dict[str, tuple[float, float]] = field(default_factory=dict)  # merged over defaults
    min_duration: float = 0.5
    window: float = 3.0                            # wait this long after an utterance for an answer
    react_gap: tuple[float, float] = (0.6, 0.05)   # after the answer (or utterance) ends
    timeout_gap: tuple[float, float] = (0.2, 0.02)  # after the window passed in silence
    gap: tuple[float, float] = (0.3, 0.02)         # between packaging robot actions
    margin: float = 0.25      # re-draw a packaging session if an INS ends this close to a PICK end point
    max_redraws: int = 1000
    final_inspection: bool = False  # record the INS of the last placement (it starts after the session)
    # object naming: an impatient operator judges a response this long (uniform range) after
    # it began and acts then, without waiting for its end; None: it waits for the end
    judge: tuple[float, float] | None = None
    retracts: int = 3         # handover: after the k-th Retract_Arm the robot gives up (say_Sorry)

    def __post_init__(self) -> None:
        unknown = set(self.durations) - set(DEFAULT_DURATIONS)
        if unknown:
            raise ValueError(f"durations for unknown labels {sorted(unknown)}")
        self.durations = {**DEFAULT_DURATIONS, **self.durations}
        if self.window <= 0 or self.min_duration < 0 or self.margin < 0 or self.max_redraws < 1:
            raise ValueError("window must be > 0, min_duration and margin >= 0, max_redraws >= 1")
        if self.retracts < 1:
            raise ValueError(f"retracts must be >= 1, got {self.retracts}")
        if self.judge is not None and not 0 <= self.judge[0] <= self.judge[1]:
            raise ValueError(f"judge must be (low, high) with 0 <= low <= high, got {self.judge}")


class _Recorder:
    """Collects one session's actions, drawing robot action durations."""

    def __init__(self, config: OperatorConfig, rng: random.Random):
        self.config, self.rng = config, rng
        self.actions: list[Action] = []

    def gauss(self, mean_sd: tuple[float, float]) -> float:
        return max(0.0, self.rng.gauss(*mean_sd))

    def robot(self, label: str, start: float) -> Action:
        dur = max(self.config.min_duration, self.rng.gauss(*self.config.durations[label]))
        s = round(start, 3)
        action = Action(label, s, round(s + dur, 3))
        self.actions.append(action)
        return action


def _task(task: str) -> str:
    if task not in TASK_SPECS:
        raise ValueError(f"unknown task {task!r}, expected one of {tuple(TASK_SPECS)}")
    return task


def _demo(name: str, actions: Iterable[Action]) -> Demonstration:
    """Sorted demonstration with `index` renumbered per label in time order."""
    return Demonstration(name, reindex(actions))


def _object_naming(rng, human, max_prompts: int, config: OperatorConfig) -> list[Action]:
    human.new_session(rng)
    rec = _Recorder(config, rng)
    t, prompts, label = 0.0, 0, "COMMAND"
    while True:
        utterance = rec.robot(label, t)
        if label in ("REWARD", "ABORT"):
            return rec.actions
        deadline = utterance.end + config.window
        heard = [r for r in human.respond(label, utterance.start, utterance.end) if r.start < deadline]
        rec.actions.extend(heard)
        if heard and config.judge is not None:   # acts once it has judged, maybe before the end
            judged = [min(r.end, r.start + rec.rng.uniform(*config.judge)) for r in heard]
            t = max([utterance.end] + judged) + rec.gauss(config.react_gap)
        elif heard:
            t = max([utterance.end] + [r.end for r in heard]) + rec.gauss(config.react_gap)
        else:
            t = deadline + rec.gauss(config.timeout_gap)
        if any(r.label == "CORRECT" for r in heard):
            label = "REWARD"
        elif prompts < max_prompts:
            label, prompts = "PROMPT", prompts + 1
        else:
            label = "ABORT"


def placement_for(pick: Action, inspections: Sequence[Action]) -> str:
    """The placement rule: from the last inspection started by the PICK's end."""
    started = [i for i in inspections if i.start <= pick.end]
    if not started:
        return "P_DQA"
    last = max(started, key=lambda i: (i.start, i.end))
    if last.end < pick.start:
        return "P_DQA"
    return "P_SQA" if last.end <= pick.end else "P_BOX"


def _packaging(rng, human, items: int, config: OperatorConfig) -> list[Action]:
    for _ in range(config.max_redraws):
        human.new_session(rng)
        rec = _Recorder(config, rng)
        inspections: list[Action] = []
        picks = []
        t = 0.0
        for _ in range(items):
            pick = rec.robot("PICK", t)
            picks.append(pick)
            place = rec.robot(placement_for(pick, inspections), pick.end + rec.gauss(config.gap))
            inspections += human.respond(place.label, place.start, place.end)
            t = place.end + rec.gauss(config.gap)
        if not config.final_inspection:
            inspections = [i for i in inspections if i.start < place.end]
        if all(abs(i.end - p) >= config.margin for i in inspections
               for pick in picks for p in (pick.start, pick.end)):
            return rec.actions + inspections
    raise RuntimeError(f"no packaging session without an inspection ending within "
                       f"{config.margin} s of a PICK in {config.max_redraws} draws")


def _handover(rng, human, config: OperatorConfig) -> list[Action]:
    """Offer until the item is taken or waved off; after the k-th retraction, give up.

    After an offer the operator waits for the person's response to end (the arm never
    moves while a hand reaches for it), then: `wave_Off` -> `Stow_Item`; a `Reach_Out`
    that began while the offer was still going on -> `Retract_Arm`, whatever its end;
    one that began after it -> `Release_Grip`; nothing within the window -> `Retract_Arm`.
    After a `Retract_Arm` the item is offered again, unless it was the k-th: then the
    robot gives up (`say_Sorry`) and the session ends.
    """
    human.new_session(rng)
    rec = _Recorder(config, rng)
    t, retracts, label = 0.0, 0, OFFER
    while True:
        act = rec.robot(label, t)
        if label in ("Release_Grip", "Stow_Item", "say_Sorry"):
            return rec.actions
        if label == "Retract_Arm":
            retracts += 1
            t = act.end + rec.gauss(config.gap)
            label = "say_Sorry" if retracts >= config.retracts else OFFER
            continue
        deadline = act.end + config.window
        heard = [r for r in human.respond(label, act.start, act.end) if r.start < deadline]
        rec.actions.extend(heard)
        if not heard:
            t, label = deadline + rec.gauss(config.timeout_gap), "Retract_Arm"
            continue
        r = max(heard, key=lambda x: (x.start, x.end))
        t = max([act.end] + [x.end for x in heard]) + rec.gauss(config.react_gap)
        if r.label == WAVE:
            label = "Stow_Item"
        else:
            label = handover_rule(act, r)


def handover_rule(offer: Action, reach: Action) -> str:
    """The end-point rule: a reach that began before the offer ended is pulled back from."""
    return "Retract_Arm" if reach.start < offer.end else "Release_Grip"


def _run_object_naming(rng, human, config, max_prompts, items):
    if max_prompts < 0:
        raise ValueError(f"max_prompts must be >= 0, got {max_prompts}")
    return _object_naming(rng, human, max_prompts, config)


def _run_packaging(rng, human, config, max_prompts, items):
    if items < 1:
        raise ValueError(f"items must be >= 1, got {items}")
    return _packaging(rng, human, items, config)


def _run_handover(rng, human, config, max_prompts, items):
    return _handover(rng, human, config)


@dataclass(frozen=True)
class TaskSpec:
    """Everything the simulator knows about one task (a task registry can absorb these)."""

    name: str
    robot: tuple[str, ...]          # robot action labels
    transitions: tuple[str, ...]    # human action labels (the model's transitions)
    human_config: type              # the random human's config dataclass
    make_human: object              # (max_prompts, **config) -> human
    protocol: object                # (rng, human, OperatorConfig, max_prompts, items) -> actions
    pattern: object                 # Demonstration -> tuple: what a session did, without timing


def _naming_pattern(demo: Demonstration) -> tuple[str, ...]:
    robot = demo.robot_actions
    answers = {v: k for k, v in ANSWER_LABELS.items()}
    out = []
    for i, a in enumerate(robot):
        if a.label not in ("COMMAND", "PROMPT"):
            continue
        until = robot[i + 1].start if i + 1 < len(robot) else float("inf")
        heard = [r for r in demo.transitions if a.start <= r.start < until]
        out.append(answers.get(heard[0].label, heard[0].label.lower()) if heard else "silent")
    return tuple(out)


def _packaging_pattern(demo: Demonstration) -> tuple[str, ...]:
    return tuple(a.label for a in demo.robot_actions if a.label in PLACEMENTS)


def _handover_pattern(demo: Demonstration) -> tuple[str, ...]:
    """Per offer: `early`/`late` reach, `wave`, or `silent`."""
    robot = demo.robot_actions
    out = []
    for i, a in enumerate(robot):
        if a.label != OFFER:
            continue
        until = robot[i + 1].start if i + 1 < len(robot) else float("inf")
        heard = [r for r in demo.transitions if a.start <= r.start < until]
        if not heard:
            out.append("silent")
        elif heard[-1].label == WAVE:
            out.append("wave")
        else:
            out.append("early" if heard[-1].start < a.end else "late")
    return tuple(out)


TASK_SPECS: dict[str, TaskSpec] = {
    "object_naming": TaskSpec(
        "object_naming", OBJECT_NAMING.actions, OBJECT_NAMING.transitions,
        ParticipantConfig, lambda max_prompts=4, **c: Participant(ParticipantConfig(max_prompts=max_prompts, **c)),
        _run_object_naming, _naming_pattern),
    "packaging": TaskSpec(
        "packaging", PACKAGING.actions, PACKAGING.transitions,
        InspectorConfig, lambda max_prompts=4, **c: Inspector(InspectorConfig(**c)),
        _run_packaging, _packaging_pattern),
    "handover": TaskSpec(
        "handover", HANDOVER.actions, HANDOVER.transitions,
        ReceiverConfig, lambda max_prompts=4, **c: Receiver(ReceiverConfig(**c)),
        _run_handover, _handover_pattern),
}
TASKS = tuple(TASK_SPECS)
ROBOT_LABELS = {name: spec.robot for name, spec in TASK_SPECS.items()}
TRANSITIONS = {name: spec.transitions for name, spec in TASK_SPECS.items()}


def default_human(task: str, max_prompts: int = 4, **config):
    """A random participant, inspector or receiver built from its config fields."""
    return TASK_SPECS[_task(task)].make_human(max_prompts, **config)


def demonstrate(task: str, rng: random.Random, human=None, *, max_prompts: int = 4, items: int = 6,
                config: OperatorConfig | None = None, name: str | None = None) -> Demonstration:
    """One demonstration of `task`, run against `human` (default: a random one)."""
    config = config or OperatorConfig()
    human = human or default_human(task, max_prompts)
    actions = TASK_SPECS[_task(task)].protocol(rng, human, config, max_prompts, items)
    return _demo(name or task, actions)


def _split_config(task: str, config: dict) -> tuple[OperatorConfig, dict]:
    op_names = {f.name for f in fields(OperatorConfig)}
    human_cls = TASK_SPECS[_task(task)].human_config
    human_names = {f.name for f in fields(human_cls)} - {"max_prompts"}
    unknown = set(config) - op_names - human_names
    if unknown:
        raise TypeError(f"unknown settings {sorted(unknown)} for {task}; known: "
                        f"{sorted(op_names | human_names)}")
    return ({k: v for k, v in config.items() if k in op_names},
            {k: v for k, v in config.items() if k in human_names})


def _sessions(task: str, seed: int, max_prompts: int, items: int, human, population: str,
              config: dict):
    """Endless demonstrations of `task` from `seed` (named later): the generator behind
    `generate` and `generate_heldout`. The default population builds its people once and
    draws only what the sessions need; the varied one draws a personality per session
    (explicit settings in `config`, and an explicit `human`, win over the drawn ones)."""
    check_population(population)
    op_settings, human_settings = _split_config(task, config)
    op = OperatorConfig(**op_settings)
    shared = human or default_human(task, max_prompts, **human_settings)
    rng = random.Random(seed)
    while True:
        if population == "default":
            yield demonstrate(task, rng, shared, max_prompts=max_prompts, items=items, config=op)
            continue
        op_drawn, human_drawn = varied_session(task, rng, max_prompts)
        person = human or default_human(task, max_prompts, **{**human_drawn, **human_settings})
        yield demonstrate(task, rng, person, max_prompts=max_prompts, items=items,
                          config=OperatorConfig(**{**op_drawn, **op_settings}))


def generate(task: str, n: int, seed: int, max_prompts: int = 4, items: int = 6, human=None,
             population: str = "default", **config) -> list[Demonstration]:
    """`n` demonstrations named `{task}_000`...; same arguments, same demonstrations.

    `config` takes OperatorConfig fields and the human's config fields
    (ParticipantConfig / InspectorConfig / ReceiverConfig). `population` is
    ``default`` or ``varied`` (`sim_humans.population`).
    """
    sessions = _sessions(task, seed, max_prompts, items, human, population, config)
    return [_renamed(next(sessions), f"{task}_{i:03d}") for i in range(n)]


def _renamed(demo: Demonstration, name: str) -> Demonstration:
    demo.name = name
    return demo


def pattern(demo: Demonstration) -> tuple[str, ...]:
    """What a session did, without timing: answers per turn, the placements in order, or
    the response kind per offer (handover)."""
    return TASK_SPECS[task_of(demo)].pattern(demo)


def task_of(demo: Demonstration) -> str:
    """The task whose robot actions `demo` has (object naming when none matches better)."""
    labels = {a.label for a in demo.robot_actions}
    best = max(TASK_SPECS, key=lambda t: len(labels & set(TASK_SPECS[t].robot)))
    return best if labels & set(TASK_SPECS[best].robot) else "object_naming"


def object_naming_patterns(max_prompts: int = 4) -> set[tuple[str, ...]]:
    """Every answer pattern the object-naming protocol allows."""
    out = set()
    for c in range(max_prompts + 1):
        out |= {p + ("correct",) for p in itertools.product(("incorrect", "silent"), repeat=c)}
    out |= set(itertools.product(("incorrect", "silent"), repeat=max_prompts + 1))
    return out


def generate_heldout(task: str, n: int, seed: int, train_demos: Sequence[Demonstration],
                     max_prompts: int = 4, items: int = 6, human=None, max_tries: int = 100_000,
                     population: str = "default", **config) -> list[Demonstration]:
    """`n` demonstrations (`{task}_heldout_000`...) whose pattern never occurs in `train_demos`.

    Rejection sampling from the same distribution as `generate`, so held-out sessions
    are the rarer ones; raises ValueError/RuntimeError when none can be found.
    """
    seen = {pattern(d) for d in train_demos}
    if task == "object_naming" and not object_naming_patterns(max_prompts) - seen:
        raise ValueError(f"training demonstrations already cover every pattern "
                         f"with max_prompts={max_prompts}")
    sessions = _sessions(task, seed, max_prompts, items, human, population, config)
    out: list[Demonstration] = []
    for _ in range(max_tries):
        if len(out) == n:
            break
        d = next(sessions)
        if pattern(d) not in seen:
            out.append(_renamed(d, f"{task}_heldout_{len(out):03d}"))
    if len(out) < n:
        raise RuntimeError(f"found only {len(out)} of {n} held-out {task} sessions in {max_tries} tries")
    return out


def write_set(demos: Sequence[Demonstration], out_dir: str | Path, fmt: str = "text",
              transitions: Iterable[str] | None = None) -> list[Path]:
    """Write demonstrations: text = one `NAME.txt` each, yaml = one `demonstrations.yaml`."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if fmt == "yaml":
        trans = sorted({a.label for d in demos for a in d.transitions} if transitions is None
                       else set(transitions))
        path = out / "demonstrations.yaml"
        path.write_text(format_yaml(demos, trans))
        return [path]
    if fmt != "text":
        raise ValueError(f"unknown format {fmt!r}, expected 'text' or 'yaml'")
    names = [d.name for d in demos]
    if len(set(names)) != len(names):
        raise ValueError("demonstration names must be unique to be written one file each")
    paths = []
    for d in demos:
        path = out / f"{d.name}.txt"
        path.write_text(format_text(d))
        paths.append(path)
    return paths
