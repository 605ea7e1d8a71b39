"""The teleoperating expert: runs each task's protocol in simulated time and records it.

Demonstrations are produced closed-loop: the operator starts a robot action, asks the
simulated human how it responds, and decides the next action from what it observed,
exactly as the rules of section V say. Every time is a simulated float (seconds),
rounded to milliseconds when an Action is made so files and memory agree.
"""
from __future__ import annotations

import itertools
import random
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Iterable, Sequence

from tcg_bt.demonstrations import Action, Demonstration, format_text, format_yaml, reindex

from .inspector import Inspector, InspectorConfig
from .participant import ANSWER_LABELS, Participant, ParticipantConfig

TASKS = ("object_naming", "packaging")
ROBOT_LABELS = {"object_naming": ("COMMAND", "PROMPT", "REWARD", "ABORT"),
                "packaging": ("PICK", "P_DQA", "P_SQA", "P_BOX")}
TRANSITIONS = {"object_naming": ("CORRECT", "INCORRECT"), "packaging": ("INS",)}
PLACEMENTS = ("P_DQA", "P_SQA", "P_BOX")
DEFAULT_DURATIONS = {  # label: (mean, sd) of a normal draw, clipped to min_duration
    "COMMAND": (2.5, 0.2), "PROMPT": (3.0, 0.2), "REWARD": (1.5, 0.1), "ABORT": (2.0, 0.1),
    "PICK": (4.0, 0.2), "P_DQA": (3.0, 0.15), "P_SQA": (2.5, 0.15), "P_BOX": (2.0, 0.1),
}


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

    def __post_init__(self) -> None:
        unknown = set(self.durations) - set(DEFAULT_DURATIONS)
        if unknown:
            raise ValueError(f"durations for unknown labels {sorted(unknown)}")
        self.durations = {**DEFAULT_DURATIONS, **self.durations}
        if self.window <= 0 or self.min_duration < 0 or self.margin < 0 or self.max_redraws < 1:
            raise ValueError("window must be > 0, min_duration and margin >= 0, max_redraws >= 1")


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
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}, expected one of {TASKS}")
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
        if heard:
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


def default_human(task: str, max_prompts: int = 4, **config):
    """A random participant or inspector built from its config fields."""
    if _task(task) == "object_naming":
        return Participant(ParticipantConfig(max_prompts=max_prompts, **config))
    return Inspector(InspectorConfig(**config))


def demonstrate(task: str, rng: random.Random, human=None, *, max_prompts: int = 4, items: int = 6,
                config: OperatorConfig | None = None, name: str | None = None) -> Demonstration:
    """One demonstration of `task`, run against `human` (default: a random one)."""
    config = config or OperatorConfig()
    human = human or default_human(task, max_prompts)
    if _task(task) == "object_naming":
        if max_prompts < 0:
            raise ValueError(f"max_prompts must be >= 0, got {max_prompts}")
        actions = _object_naming(rng, human, max_prompts, config)
    else:
        if items < 1:
            raise ValueError(f"items must be >= 1, got {items}")
        actions = _packaging(rng, human, items, config)
    return _demo(name or task, actions)


def _split_config(task: str, config: dict) -> tuple[OperatorConfig, dict]:
    op_names = {f.name for f in fields(OperatorConfig)}
    human_cls = ParticipantConfig if _task(task) == "object_naming" else InspectorConfig
    human_names = {f.name for f in fields(human_cls)} - {"max_prompts"}
    unknown = set(config) - op_names - human_names
    if unknown:
        raise TypeError(f"unknown settings {sorted(unknown)} for {task}; known: "
                        f"{sorted(op_names | human_names)}")
    return (OperatorConfig(**{k: v for k, v in config.items() if k in op_names}),
            {k: v for k, v in config.items() if k in human_names})


def generate(task: str, n: int, seed: int, max_prompts: int = 4, items: int = 6, human=None,
             **config) -> list[Demonstration]:
    """`n` demonstrations named `{task}_000`...; same arguments, same demonstrations.

    `config` takes OperatorConfig fields and ParticipantConfig/InspectorConfig fields.
    """
    op, human_config = _split_config(task, config)
    human = human or default_human(task, max_prompts, **human_config)
    rng = random.Random(seed)
    return [demonstrate(task, rng, human, max_prompts=max_prompts, items=items, config=op,
                        name=f"{task}_{i:03d}") for i in range(n)]


def pattern(demo: Demonstration) -> tuple[str, ...]:
    """What a session did, without timing: answers per turn, or the placements in order."""
    robot = demo.robot_actions
    if any(a.label in PLACEMENTS or a.label == "PICK" for a in robot):
        return tuple(a.label for a in robot if a.label in PLACEMENTS)
    answers = {v: k for k, v in ANSWER_LABELS.items()}
    out = []
    for i, a in enumerate(robot):
        if a.label not in ("COMMAND", "PROMPT"):
            continue
        until = robot[i + 1].start if i + 1 < len(robot) else float("inf")
        heard = [r for r in demo.transitions if a.start <= r.start < until]
        out.append(answers.get(heard[0].label, heard[0].label.lower()) if heard else "silent")
    return tuple(out)


def object_naming_patterns(max_prompts: int = 4) -> set[tuple[str, ...]]:
    """Every answer pattern the object-naming protocol allows."""
    out = set()
    for c in range(max_prompts + 1):
        out |= {p + ("correct",) for p in itertools.product(("incorrect", "silent"), repeat=c)}
    out |= set(itertools.product(("incorrect", "silent"), repeat=max_prompts + 1))
    return out


def generate_heldout(task: str, n: int, seed: int, train_demos: Sequence[Demonstration],
                     max_prompts: int = 4, items: int = 6, human=None, max_tries: int = 100_000,
                     **config) -> list[Demonstration]:
    """`n` demonstrations (`{task}_heldout_000`...) whose pattern never occurs in `train_demos`.

    Rejection sampling from the same distribution as `generate`, so held-out sessions
    are the rarer ones; raises ValueError/RuntimeError when none can be found.
    """
    seen = {pattern(d) for d in train_demos}
    if task == "object_naming" and not object_naming_patterns(max_prompts) - seen:
        raise ValueError(f"training demonstrations already cover every pattern "
                         f"with max_prompts={max_prompts}")
    op, human_config = _split_config(task, config)
    human = human or default_human(task, max_prompts, **human_config)
    rng = random.Random(seed)
    out: list[Demonstration] = []
    for _ in range(max_tries):
        if len(out) == n:
            break
        d = demonstrate(task, rng, human, max_prompts=max_prompts, items=items, config=op,
                        name=f"{task}_heldout_{len(out):03d}")
        if pattern(d) not in seen:
            out.append(d)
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
