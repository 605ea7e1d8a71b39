"""Section VI reproduced on simulated data: the TCG against two baselines, with perception noise.

Every set comes from `sim_humans` with fixed seeds, so a run is deterministic:

- object naming: 165 demonstrations, the first 123 train and the last 42 validate
  (the paper's split); packaging: 30 train, 10 validate with 6 items (60 placements);
  handover (the third task, `sim_humans.receiver`): 30 train, 20 validate;
- held-out sets (`generate_heldout`): sessions whose answer pattern or placement
  sequence never occurs in training;
- protocol variants learned with no code change: 3 prompts instead of 4, 4 items
  instead of 6 (train + validate);
- models on the same data: ``tcg`` (Allen relations), ``point`` (relations
  collapsed to before/after/equal), ``fsm`` (context-free: node and trigger only);
- perception noise on the validation sets: `sim_humans.NoisyPerception` between
  the simulated human and the model at each noise level. A session succeeds when
  the produced sequence is the recorded one (the protocol's answer to what the
  human really did) and the session ended by itself; sessions that did not end
  (cut at twice the recording's length, or stalled) are counted in ``not_ended``.
  The noise stage records what it did: ``recoverable`` counts the sessions with no
  real response missed or relabelled, ``reproduced_recoverable`` those reproduced;
  `Config.kinds` adds one row per noise kind alone, `Config.noise` a `NoiseProfile`
  instead of the one-rate stage, `Config.profiles` rows with a profile on training and
  validation alike (`perception_rows`); the selector uses the model's perception
  model unless `Config.perception` is False.

Decisions are teacher-forced (each recorded decision taken with the recorded past,
through the same perception as the closed-loop run); ``placements`` counts the
decisions whose recorded answer is a placement (P_DQA, P_SQA, P_BOX).
"""
from __future__ import annotations

import random
import sys
import time
from dataclasses import asdict, dataclass, field
from typing import Callable, Sequence

from ..context import Span
from ..demonstrations import Action, Demonstration
from ..learning import learn
from ..model import TCGModel
from ..policy import PolicySelector

from ..replay import anchored_responses, decision_log, replay_one
from ..tasks import PLACEMENTS, TRANSITIONS  # PLACEMENTS: P_DQA, P_SQA, P_BOX
from .plotting import PLOT_STYLE, panels, save_png

MODELS = ("tcg", "point", "fsm")
MODEL_OPTIONS = {"tcg": {}, "point": {"relations": "point"}, "fsm": {"features": ("L", "T")}}
NOISE_LEVELS = (0.0, 0.05, 0.10, 0.20)
CALIBRATION = 10   # clean training recordings a profile row's TCG calibrates its perception on
COLUMNS = ("task", "set", "model", "noise", "sessions", "reproduced", "rate", "not_ended",
           "decisions", "decisions_correct", "placements", "placements_correct",
           "recoverable", "reproduced_recoverable", "of_recoverable", "kind")


@dataclass(frozen=True)
class Config:
    """Sizes and seeds of one run; `quick()` is the small version for CI."""

    seed: int = 1
    naming_demos: int = 165
    naming_train: int = 123
    packaging_demos: int = 40
    packaging_train: int = 30
    heldout: int = 40
    noise_levels: tuple[float, ...] = NOISE_LEVELS
    noise_repeats: int = 25  # each noisy validation session is run this many times, new noise each
    noise: str = "legacy"    # "legacy" (NoisyPerception) or a NoiseProfile name scaled by the level
    kinds: bool = False      # also one tcg row per noise kind alone, at every noise level
    perception: bool = True  # the selector's perception model (`tcg_bt.perception`)
    profiles: tuple[str, ...] = ()  # rows with these profiles on training and validation alike
    train_noise: tuple[str, ...] = ()   # rows learned through these (legacy, speech, vision) at
                                        # each noise level (`train_noise_rows`)
    variants: bool = True
    handover: bool = True    # rows of the third task
    handover_demos: int = 50
    handover_train: int = 30
    tree: bool = False       # noise-free sessions closed-loop through the behaviour tree
    tree_hz: float = 100.0   # its tick rate on the simulated clock
    recoverable: bool = False   # rows with only recoverable noise through a 10 Hz tree
                                # (`recoverable_rows`)

    @classmethod
    def quick(cls, seed: int = 1) -> "Config":
        return cls(seed=seed, naming_demos=60, naming_train=45, packaging_demos=40,
                   packaging_train=30, heldout=10, noise_repeats=1)


@dataclass
class TaskData:
    """One task (or protocol variant): its protocol settings, training set and evaluation sets."""

    name: str
    task: str
    max_prompts: int
    items: int
    train: list[Demonstration]
    sets: dict[str, list[Demonstration]]
    noisy: bool   # whether the noise levels run on its validation set

    @property
    def longest(self) -> float:
        """Length of the longest session of this protocol, in training or evaluation."""
        demos = self.train + [d for s in self.sets.values() for d in s]
        return max(d.end - d.start for d in demos)


@dataclass
class Row:
    task: str
    set: str
    model: str
    noise: float
    sessions: int
    reproduced: int
    not_ended: int
    decisions: int
    decisions_correct: int
    placements: int
    placements_correct: int
    train: int
    max_prompts: int
    items: int
    repeats: int
    failures: list[dict] = field(default_factory=list)
    recoverable: int = 0              # sessions with no real response missed nor relabelled
    reproduced_recoverable: int = 0
    kind: str = ""                    # the noise kind alone ("" = every kind), or the profile

    @property
    def of_recoverable(self) -> float:
        return self.reproduced_recoverable / self.recoverable if self.recoverable else 0.0

    @property
    def rate(self) -> float:
        return self.reproduced / self.sessions if self.sessions else 0.0

    def to_dict(self) -> dict:
        d = asdict(self)
        d["rate"] = self.rate
        d["of_recoverable"] = self.of_recoverable
        if self.kind.startswith(TRAIN_KIND):
            d["interval"] = list(wilson(self.reproduced, self.sessions))
        return d


# --- data ---------------------------------------------------------------------------------

def build_tasks(config: Config = Config()) -> list[TaskData]:
    """The demonstration sets of every row, generated from `config.seed`."""
    from sim_humans import generate, generate_heldout
    specs = [("object_naming", "object_naming", 4, 6, config.naming_demos, config.naming_train, True),
             ("packaging", "packaging", 4, 6, config.packaging_demos, config.packaging_train, True)]
    if config.variants:
        specs += [("object_naming/3_prompts", "object_naming", 3, 6, config.naming_demos,
                   config.naming_train, False),
                  ("packaging/4_items", "packaging", 4, 4, config.packaging_demos,
                   config.packaging_train, False)]
    if config.handover:   # the third task (sim_humans.receiver); last, so the seeds above stay
        specs.append(("handover", "handover", 4, 6, config.handover_demos, config.handover_train, True))
    out = []
    for i, (name, task, prompts, items, n, n_train, noisy) in enumerate(specs):
        seed = config.seed * 1000 + 10 * i
        demos = generate(task, n, seed, max_prompts=prompts, items=items)
        train, validation = demos[:n_train], demos[n_train:]
        sets = {"validation": validation}
        if config.heldout and noisy:
            sets["heldout"] = generate_heldout(task, config.heldout, seed + 1, train,
                                               max_prompts=prompts, items=items)
        out.append(TaskData(name, task, prompts, items, train, sets, noisy))
    return out


def learn_model(data: TaskData, model: str) -> TCGModel:
    return learn(data.train, TRANSITIONS[data.task], **MODEL_OPTIONS[model])


# --- perception ---------------------------------------------------------------------------

class SessionNoise:
    """The noise of one session: robot action k gets its own `NoisyPerception` seeded by
    (key, k), so every model sees the same corruption of the same responses."""

    def __init__(self, rate: float, key: str, labels: Sequence[str], kinds: Sequence[str] | None = None):
        self.rate, self.key, self.labels = rate, key, tuple(labels)
        self.kinds = kinds
        self.report: dict[str, int] = {}     # what the last `corrupt` did
        self.damage: dict[str, int] = {}     # what `recorded` did to the whole recording

    def corrupt(self, k: int, responses: Sequence[tuple[str, float, float]],
                robot: tuple[str, float, float]) -> list[tuple[str, float, float]]:
        from sim_humans import NoisyPerception
        if self.rate == 0:
            self.report = {}
            return list(responses)
        noisy = NoisyPerception(self.rate, random.Random(f"{self.key}:{k}"), labels=self.labels,
                                kinds=self.kinds)
        obs = [Action(lab, s, e, True) for lab, s, e in responses]
        out = noisy.apply(obs, [Action(robot[0], robot[1], robot[2])])
        self.report = noisy.report
        return [(a.label, a.start, a.end) for a in out]

    @property
    def recoverable(self) -> bool:
        """No real response of the recording was missed or relabelled (after `recorded`)."""
        from sim_humans.noise import UNRECOVERABLE
        return not any(self.damage.get(k, 0) for k in UNRECOVERABLE)

    def closed_loop(self) -> Callable:
        """A `replay_one` perception callback: the k-th call is the k-th robot action."""
        calls = [0]

        def perceive(responses, robot_action):
            k = calls[0]
            calls[0] += 1
            return self.corrupt(k, responses, robot_action)
        return perceive

    def recorded(self, model: TCGModel, demo: Demonstration) -> list[Span]:
        """The recording's observations as this noise would have them perceived."""
        robot = demo.robot_actions
        anchored = anchored_responses(demo, model.tolerance)
        out = []
        self.damage = {}
        for k, a in enumerate(robot):
            per = [(label, a.start + s, a.start + e) for label, s, e in anchored.get(k, ())]
            out += [Span(*r[:3]) for r in self.corrupt(k, per, (a.label, a.start, a.end))]
            for key, n in self.report.items():
                self.damage[key] = self.damage.get(key, 0) + n
        return out


class ProfileNoise(SessionNoise):
    """`SessionNoise` with a `sim_humans.NoiseProfile`: each kind on its own rate, one
    per-session rate multiplier (drawn from the session's key), confidences, and
    detections reported only once they ended where the profile says so."""

    def __init__(self, profile, key: str, labels: Sequence[str]):
        from sim_humans import PerceptionNoise
        super().__init__(1.0, key, labels)
        self.profile = profile
        self.session_rate = PerceptionNoise.draw_session_rate(profile, random.Random(f"{key}:session"))

    def corrupt(self, k, responses, robot):
        from sim_humans import PerceptionNoise
        noisy = PerceptionNoise(self.profile, random.Random(f"{self.key}:{k}"), self.labels,
                                session_rate=self.session_rate)
        out = noisy.apply([Action(lab, s, e, True) for lab, s, e in responses],
                          [Action(robot[0], robot[1], robot[2])])
        self.report = noisy.report
        return [(d.label, d.start, d.end, {"confidence": d.confidence, "complete": d.complete})
                for d in out]


# --- running ------------------------------------------------------------------------------

def evaluate(model: TCGModel, demos: Sequence[Demonstration], noise: float = 0.0,
             repeats: int = 1, key: str = "", labels: Sequence[str] = (), span: float | None = None,
             tree_hz: float | None = None, make_noise: Callable | None = None,
             perception: bool = True, tree_noise: bool = False) -> tuple[dict, list]:
    """Counts for one row and the per-session `ReplayResult`s (noise-free when noise is 0).

    Every session may run for twice `span` (default: the longest recording in `demos`)
    before it counts as not ended. `make_noise(noise, key, labels)` builds each session's
    noise (default `SessionNoise`); `perception` switches the selector's perception model.
    With `tree_hz`, the noise-free sessions run through a `TCGSelector` tree ticked at that
    rate; with `tree_noise` too, the noisy ones as well (the noise between the recording and
    the tree's human leaf, `NoisyReplayHuman`).
    """
    counts = dict(sessions=0, reproduced=0, not_ended=0, decisions=0, decisions_correct=0,
                  placements=0, placements_correct=0, recoverable=0, reproduced_recoverable=0)
    make_noise = make_noise or SessionNoise
    results = []
    span = max((d.end - d.start for d in demos), default=0.0) if span is None else span
    for rep in range(repeats if noise > 0 else 1):
        for i, demo in enumerate(demos):
            noisy = make_noise(noise, f"{key}:{noise}:{rep}:{i}", labels) if noise > 0 else None
            # under noise a model may rightly run longer than the recording (a missed
            # CORRECT leads to prompts and an ABORT): the horizon is the longest recording's
            if tree_hz and (noisy is None or tree_noise):   # through a TCGSelector tree
                from ..bt.replay_tree import replay_tree
                r = replay_tree(model, demo, hz=tree_hz,
                                build=None if noisy is None else noisy_tree(demo, noisy),
                                horizon=None if noisy is None
                                else 2 * max(span, demo.end - demo.start, 1.0))
            else:
                r = replay_one(model, demo, selector=PolicySelector(model, perception=perception),
                               perception=noisy.closed_loop() if noisy else None,
                               horizon=2 * max(span, demo.end - demo.start, 1.0))
            if rep:
                r.name = f"{r.name}#{rep}"
            results.append(r)
            log = decision_log(model, demo, perceived(model, noisy, demo, perception))
            recoverable = noisy is None or noisy.recoverable
            counts["recoverable"] += recoverable
            counts["reproduced_recoverable"] += recoverable and r.match
            counts["sessions"] += 1
            counts["reproduced"] += r.match
            counts["not_ended"] += r.outcome != "success"
            counts["decisions"] += len(log)
            counts["decisions_correct"] += sum(t == p for t, p in log)
            counts["placements"] += sum(t in PLACEMENTS for t, _ in log)
            counts["placements_correct"] += sum(t in PLACEMENTS and t == p for t, p in log)
    return counts, results


class NoisyReplayHuman:
    """The recording's responses (`tcg_bt.bt.humans.ReplayHuman`) as a noise stage perceives
    them: what the tree's human leaf reports for the k-th robot action is `noisy.corrupt`
    of the recorded responses to it (the noise of the event-driven replay, seed for seed)."""

    def __init__(self, demo: Demonstration, noisy: SessionNoise, tolerance: float = 0.05):
        from ..bt.humans import ReplayHuman
        self.recorded = ReplayHuman(demo, tolerance)
        self.noisy = noisy

    def new_session(self, rng: random.Random) -> None:
        self.recorded.new_session(rng)

    def durations(self, model: TCGModel):
        return self.recorded.durations(model)

    def respond(self, label: str, start: float, expected_end: float) -> list[Action]:
        k = self.recorded.k
        real = [(a.label, a.start, a.end) for a in self.recorded.respond(label, start, expected_end)]
        out = []
        for lab, s, e, *_ in self.noisy.corrupt(k, real, (label, start, expected_end)):
            s = max(s, start)
            out.append(Action(lab, s, max(e, s), True))
        return out


def noisy_tree(demo: Demonstration, noisy: SessionNoise) -> Callable:
    """A `replay_tree` build: the generic tree with `NoisyReplayHuman` as its human."""
    from ..bt.loading import generic_tree

    def build(model, clock, human=None, seed=0, executor=None):
        return generic_tree(model, clock, human=NoisyReplayHuman(demo, noisy, model.tolerance),
                            seed=seed, executor=executor)
    return build


def perceived(model: TCGModel, noisy: SessionNoise | None, demo: Demonstration,
              perception: bool = True) -> list[Span] | None:
    """The recording's observations as the selector keeps them (teacher forcing): the noisy
    ones, merged and gated by the model's perception model when it is on; None when
    noise-free (the recording itself)."""
    if noisy is None:
        return None
    spans = noisy.recorded(model, demo)
    if perception and model.perception is not None:
        from ..perception import filter_spans
        spans = [Span(*x) for x in filter_spans(model.perception, spans, model.tolerance)]
    return spans


def plan(config: Config, tasks: Sequence[TaskData]) -> list[tuple[TaskData, str, str, float]]:
    """(task, set, model, noise) of every row, in table order."""
    out = []
    for data in tasks:
        for set_name in data.sets:
            levels = config.noise_levels if data.noisy and set_name == "validation" else (0.0,)
            for model in MODELS:
                for noise in levels:
                    out.append((data, set_name, model, noise))
    return out


def run(config: Config = Config(), progress: Callable[[int, int, str], None] | None = None
        ) -> list[Row]:
    """Every row of the experiments table."""
    tasks = build_tasks(config)
    jobs = plan(config, tasks)
    models: dict[tuple[str, str], TCGModel] = {}
    rows = []
    for n, (data, set_name, model_name, noise) in enumerate(jobs):
        if progress:
            progress(n, len(jobs), f"{data.name} {set_name} {model_name} noise {noise:.2f}")
        model = models.get((data.name, model_name))
        if model is None:
            model = models[(data.name, model_name)] = learn_model(data, model_name)
        repeats = config.noise_repeats if noise > 0 else 1
        counts, results = evaluate(model, data.sets[set_name], noise, repeats,
                                   key=f"{config.seed}:{data.name}:{set_name}",
                                   labels=TRANSITIONS[data.task], span=data.longest,
                                   tree_hz=config.tree_hz if config.tree else None,
                                   make_noise=noise_maker(config), perception=config.perception)
        rows.append(Row(task=data.name, set=set_name, model=model_name, noise=noise,
                        train=len(data.train), max_prompts=data.max_prompts, items=data.items,
                        repeats=repeats,
                        failures=[{"name": r.name, "reason": r.reason} for r in results if not r.match],
                        **counts))
    rows += perception_rows(config, tasks, models, progress)
    rows += train_noise_rows(config, tasks, models, progress)
    if config.recoverable:
        rows += recoverable_rows(config, tasks, models, progress)
    if progress:
        progress(len(jobs), len(jobs), "done")
    return rows


# --- noise kinds and perception profiles (issue 12) ----------------------------------------

def noise_maker(config: Config, kind: str | None = None) -> Callable:
    """`make_noise(level, key, labels)` for `evaluate`: the legacy one-rate stage, or the
    config's profile at that level; `kind` alone when given."""
    if config.noise == "legacy":
        def make(level, key, labels):
            return SessionNoise(level, key, labels, kinds=None if kind is None else (kind,))
        return make
    from sim_humans import profile
    base = profile(config.noise)

    def make(level, key, labels):
        p = base.at(level)
        return ProfileNoise(p if kind is None else p.only(kind), key, labels)
    return make


def noise_kinds(config: Config) -> tuple[str, ...]:
    from sim_humans.noise import KINDS, LEGACY_KINDS
    return LEGACY_KINDS if config.noise == "legacy" else KINDS


def perception_rows(config: Config, tasks: Sequence[TaskData], models: dict,
                    progress: Callable | None = None) -> list[Row]:
    """With `config.kinds`: one tcg row per noise kind alone and noise level; with
    `config.profiles`: per profile, the TCG learned from clean recordings and validated
    through the profile (`kind` PROFILE/validation), then the TCG and baselines learned
    from training sets recorded through that perception and validated through it
    (`kind` PROFILE), and that TCG with its perception model calibrated on the first
    `CALIBRATION` clean training recordings (`kind` PROFILE/calibrated)."""
    from sim_humans import TRANSITIONS
    rows = []
    for data in tasks:
        if not data.noisy:
            continue
        common = dict(key=f"{config.seed}:{data.name}:validation", labels=TRANSITIONS[data.task],
                      span=data.longest, perception=config.perception)
        if config.kinds:
            model = models.get((data.name, "tcg")) or learn_model(data, "tcg")
            for kind in noise_kinds(config):
                for noise in config.noise_levels:
                    if noise == 0:
                        continue
                    if progress:
                        progress(0, 1, f"{data.name} {kind} alone noise {noise:.2f}")
                    counts, results = evaluate(model, data.sets["validation"], noise,
                                               config.noise_repeats,
                                               make_noise=noise_maker(config, kind), **common)
                    rows.append(_row(data, "validation", "tcg", noise, config.noise_repeats,
                                     counts, results, kind))
        for name in config.profiles:
            from sim_humans import PerceptionNoise, corrupt_demonstration, profile
            prof = profile(name)

            def make(_level, key, labels, prof=prof):
                return ProfileNoise(prof, key, labels)
            # the TCG learned from clean recordings, validated through the profile
            model = models.get((data.name, "tcg")) or learn_model(data, "tcg")
            counts, results = evaluate(model, data.sets["validation"], 1.0, config.noise_repeats,
                                       make_noise=make, **common)
            rows.append(_row(data, "validation", "tcg", 1.0, config.noise_repeats, counts,
                             results, f"{name}/validation"))
            rng = random.Random(f"{config.seed}:{data.name}:{name}:train")
            noise = PerceptionNoise(prof, rng, TRANSITIONS[data.task])
            train = [corrupt_demonstration(d, noise)[0] for d in data.train]
            noisy_data = TaskData(data.name, data.task, data.max_prompts, data.items, train,
                                  data.sets, data.noisy)
            for model_name in MODELS:
                if progress:
                    progress(0, 1, f"{data.name} {model_name} profile {name}")
                model = learn_model(noisy_data, model_name)
                counts, results = evaluate(model, data.sets["validation"], 1.0, config.noise_repeats,
                                           make_noise=make, **common)
                rows.append(_row(data, "validation", model_name, 1.0, config.noise_repeats,
                                 counts, results, name))
                if model_name == "tcg":   # ... its perception model from a few clean recordings
                    from ..perception import calibrate
                    model = calibrate(model, data.train[:CALIBRATION])
                    counts, results = evaluate(model, data.sets["validation"], 1.0,
                                               config.noise_repeats, make_noise=make, **common)
                    rows.append(_row(data, "validation", "tcg", 1.0, config.noise_repeats, counts,
                                     results, f"{name}/calibrated"))
    return rows


def _row(data: TaskData, set_name: str, model: str, noise: float, repeats: int, counts: dict,
         results: list, kind: str) -> Row:
    return Row(task=data.name, set=set_name, model=model, noise=noise, train=len(data.train),
               max_prompts=data.max_prompts, items=data.items, repeats=repeats, kind=kind,
               failures=[{"name": r.name, "reason": r.reason} for r in results if not r.match],
               **counts)


# --- learned through perception (issue 21) --------------------------------------------------

TRAIN_KIND = "train-"          # kind of the rows learned through noise: train-PROFILE@LEVEL/VARIANT
# how each row's TCG is learned from the noisy training set:
#   as-is: as today (every detection a response); perceived: `learn(perceived=True)`;
#   perceived+clean: the same with `CALIBRATION` clean recordings (`clean=`);
#   trick-sessions: only the sessions with at most one response per robot action and none
#   shorter than TRICK_SHORT; trick-drop: same-label pieces closer than TRICK_SHORT merged,
#   detections shorter than TRICK_SHORT dropped, in training and at run time
TRAIN_VARIANTS = ("as-is", "perceived", "perceived+clean", "trick-sessions", "trick-drop")
TRICK_SHORT = 0.5


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The 95 % Wilson score interval of k successes in n."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    mid = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * (p * (1 - p) / n + z * z / (4 * n * n)) ** 0.5 / (1 + z * z / n)
    return (round(max(0.0, mid - half), 4), round(min(1.0, mid + half), 4))


def corrupt_training(data: TaskData, name: str, level: float, seed: int) -> list[Demonstration]:
    """The training set as recorded through `name` (legacy: the one-rate stage; else a
    profile with every kind at `level`), a fixed seed per task, noise and level."""
    from sim_humans import TRANSITIONS as SIM_TRANSITIONS
    labels = SIM_TRANSITIONS[data.task]
    out = []
    if name == "legacy":
        from ..demonstrations import reindex
        for i, d in enumerate(data.train):
            noise = SessionNoise(level, f"{seed}:{data.name}:train:{level}:{i}", labels)
            spans = noise.recorded(_TOLERANCE, d)
            acts = list(d.robot_actions) + [Action(x.label, x.start, max(x.end, x.start), True)
                                            for x in spans]
            out.append(Demonstration(d.name, reindex(acts), d.source))
        return out
    from sim_humans import PerceptionNoise, corrupt_demonstration, profile
    noise = PerceptionNoise(profile(name).at(level),
                            random.Random(f"{seed}:{data.name}:{name}:{level}:train"), labels)
    return [corrupt_demonstration(d, noise)[0] for d in data.train]


class _Tolerance:
    tolerance = 0.05


_TOLERANCE = _Tolerance()


def _few_responses(demo: Demonstration) -> bool:
    """Trick 1's test: at most one response per robot action, none shorter than TRICK_SHORT."""
    anchored = anchored_responses(demo, 0.05)
    return all(len(v) <= 1 for v in anchored.values()) and \
        all(a.end - a.start >= TRICK_SHORT for a in demo.transitions)


def _dropped_short(demo: Demonstration) -> Demonstration:
    """Trick 2 in training: pieces merged, short detections dropped."""
    from ..demonstrations import reindex
    merged: list[list] = []
    last: dict[str, list] = {}
    for a in sorted(demo.transitions, key=lambda a: (a.start, a.end)):
        prev = last.get(a.label)
        if prev is not None and a.start - prev[2] < TRICK_SHORT:
            prev[2] = max(prev[2], a.end)
            continue
        item = [a.label, a.start, a.end]
        merged.append(item)
        last[a.label] = item
    kept = [Action(lab, s, e, True) for lab, s, e in merged if e - s >= TRICK_SHORT]
    return Demonstration(demo.name, reindex(list(demo.robot_actions) + kept), demo.source)


def learn_through(data: TaskData, train: list[Demonstration], variant: str) -> TCGModel:
    import dataclasses
    labels = TRANSITIONS[data.task]
    if variant == "as-is":
        return learn(train, labels)
    if variant == "perceived":
        return learn(train, labels, perceived=True)
    if variant == "perceived+clean":
        return learn(train, labels, perceived=True, clean=data.train[:CALIBRATION])
    if variant == "trick-sessions":
        kept = [d for d in train if _few_responses(d)]
        return learn(kept or train[:1], labels)
    if variant == "trick-drop":
        model = learn([_dropped_short(d) for d in train], labels)
        if model.perception is not None:     # and at run time: nothing shorter is a response
            model.perception = dataclasses.replace(model.perception, labels={
                k: dataclasses.replace(p, floor=max(p.floor, TRICK_SHORT))
                for k, p in model.perception.labels.items()})
        return model
    raise ValueError(f"unknown variant {variant!r}")


def train_noise_rows(config: Config, tasks: Sequence[TaskData], models: dict,
                     progress: Callable | None = None) -> list[Row]:
    """With `config.train_noise`: per noisy task, noise (legacy or a profile), level and
    `TRAIN_VARIANTS`, the TCG learned from the training set recorded through that noise,
    replayed on the clean validation and held-out sets (noise 0) and on the validation set
    through the same noise; and the TCG learned clean through the same noise (`clean`)."""
    import warnings
    from sim_humans import TRANSITIONS as SIM_TRANSITIONS
    rows = []
    for data in tasks:
        if not data.noisy:
            continue
        labels = SIM_TRANSITIONS[data.task]
        for name in config.train_noise:
            if name == "legacy":
                make = lambda level, key, labels: SessionNoise(level, key, labels)   # noqa: E731
            else:
                from sim_humans import profile
                base = profile(name)
                make = lambda level, key, labels, base=base: ProfileNoise(base.at(level), key, labels)  # noqa: E731
            for level in config.noise_levels:
                if level == 0:
                    continue
                train = corrupt_training(data, name, level, config.seed)
                variants = [("clean", None)] + [(v, train) for v in TRAIN_VARIANTS]
                for variant, demos in variants:
                    if progress:
                        progress(0, 1, f"{data.name} learned through {name}@{level:g} {variant}")
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        model = models.get((data.name, "tcg")) or learn_model(data, "tcg") \
                            if demos is None else learn_through(data, demos, variant)
                    kind = f"{TRAIN_KIND}{name}@{level:g}/{variant}"
                    for set_name in ("validation", "heldout"):
                        if set_name not in data.sets:
                            continue
                        counts, results = evaluate(model, data.sets[set_name], 0.0, 1,
                                                   labels=labels, span=data.longest,
                                                   perception=config.perception)
                        rows.append(_row(data, set_name, "tcg", 0.0, 1, counts, results, kind))
                    counts, results = evaluate(
                        model, data.sets["validation"], level, config.noise_repeats,
                        key=f"{config.seed}:{data.name}:validation", labels=labels,
                        span=data.longest, make_noise=make, perception=config.perception)
                    rows.append(_row(data, "validation", "tcg", level, config.noise_repeats,
                                     counts, results, kind))
    return rows


# --- only recoverable noise, through the tree (issue 21) ------------------------------------

RECOVERABLE_KIND = "tree:recoverable"    # kind of `recoverable_rows`
RECOVERABLE_HZ = 10.0


def recoverable_rows(config: Config, tasks: Sequence[TaskData], models: dict,
                     progress: Callable | None = None) -> list[Row]:
    """Per noisy task and noise level, the TCG learned clean, its validation sessions through
    the `recoverable` profile at that level (fragments and split responses at the level's
    rate, onsets and offsets a little late, nothing missed or relabelled: every session is
    recoverable), closed-loop through a `TCGSelector` tree ticked at `RECOVERABLE_HZ`."""
    from sim_humans import TRANSITIONS as SIM_TRANSITIONS, profile
    base = profile("recoverable")

    def make(level, key, labels):
        return ProfileNoise(base.at(level), key, labels)
    rows = []
    for data in tasks:
        if not data.noisy:
            continue
        model = models.get((data.name, "tcg")) or learn_model(data, "tcg")
        for level in config.noise_levels:
            if level == 0:
                continue
            if progress:
                progress(0, 1, f"{data.name} recoverable noise {level:.2f} through the tree")
            counts, results = evaluate(model, data.sets["validation"], level, config.noise_repeats,
                                       key=f"{config.seed}:{data.name}:validation",
                                       labels=SIM_TRANSITIONS[data.task], span=data.longest,
                                       tree_hz=RECOVERABLE_HZ, make_noise=make,
                                       perception=config.perception, tree_noise=True)
            rows.append(_row(data, "validation", "tcg", level, config.noise_repeats, counts,
                             results, RECOVERABLE_KIND))
    return rows


# --- output -------------------------------------------------------------------------------

def _cell(row: Row, col: str) -> str:
    if col == "interval":
        if not row.kind.startswith(TRAIN_KIND):
            return ""
        lo, hi = wilson(row.reproduced, row.sessions)
        return f"{100 * lo:.1f}-{100 * hi:.1f}%"
    if col == "rate":
        return f"{100 * row.rate:.1f}%"
    if col == "noise":
        return f"{row.noise:.2f}" if row.kind.split("/")[0] not in _profile_names() else "-"
    if col == "of_recoverable":
        return f"{100 * row.of_recoverable:.1f}%" if row.recoverable else "-"
    if col == "kind":
        return row.kind or "all"
    if col in ("placements", "placements_correct") and row.placements == 0:
        return "-"
    return str(getattr(row, col))


def _profile_names() -> tuple[str, ...]:
    from sim_humans import PROFILES
    return tuple(PROFILES)


def format_table(rows: Sequence[Row]) -> str:
    columns = COLUMNS if any(r.kind for r in rows) else COLUMNS[:-1]   # `kind` when there are some
    if any(r.kind.startswith(TRAIN_KIND) for r in rows):
        columns = columns + ("interval",)
    cells = [list(columns)] + [[_cell(r, c) for c in columns] for r in rows]
    widths = [max(len(line[i]) for line in cells) for i in range(len(columns))]
    left = {"task", "set", "model"}

    def fmt(line):
        return "  ".join(v.ljust(w) if c in left else v.rjust(w)
                         for v, w, c in zip(line, widths, columns)).rstrip()
    out = [fmt(cells[0]), fmt(["-" * w for w in widths])]
    out += [fmt(line) for line in cells[1:]]
    return "\n".join(out)


def to_json(rows: Sequence[Row]) -> dict:
    return {"rows": [r.to_dict() for r in rows]}


def plot(rows: Sequence[Row], path) -> None:
    """Success rate against noise, one panel per task, one curve per model (PNG)."""
    curves: dict[str, dict[str, list[tuple[float, float]]]] = {}
    for r in rows:
        if r.set == "validation" and not r.kind:
            curves.setdefault(r.task, {}).setdefault(r.model, []).append((r.noise, r.rate))
    ceilings = ceiling_curves(rows)
    tasks = [t for t, by_model in curves.items() if any(len(v) > 1 for v in by_model.values())]
    tasks = tasks or list(curves)
    plt, fig, axes = panels(len(tasks))
    for ax, task in zip(axes, tasks):
        for model in MODELS:   # tcg drawn widest, so a baseline on top of it leaves it visible
            pts = sorted(curves[task].get(model, []))
            if pts:
                ax.plot([100 * x for x, _ in pts], [100 * y for _, y in pts], label=model,
                        **PLOT_STYLE[model])
        plot_ceiling(ax, ceilings.get(task, []))
        ax.set_title(f"{task} (validation)")
        ax.set_xlabel("perception noise (%)")
        ax.set_ylabel("sessions reproduced (%)")
        ax.set_ylim(-5, 105)
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small", loc="best")
    save_png(plt, fig, path)


def ceiling_curves(rows: Sequence[Row]) -> dict[str, list[tuple[float, float, float]]]:
    """Per task: (noise, recoverable share, tcg share of the recoverable) of the tcg rows."""
    out: dict[str, list[tuple[float, float, float]]] = {}
    for r in rows:
        if r.set == "validation" and r.model == "tcg" and not r.kind and r.sessions:
            out.setdefault(r.task, []).append((r.noise, r.recoverable / r.sessions, r.of_recoverable))
    return {t: sorted(v) for t, v in out.items()}


def plot_ceiling(ax, points: Sequence[tuple[float, float, float]]) -> None:
    """The ceiling beside the curves: the share of sessions in which no real response was
    missed or relabelled (a policy acting on perception can still act as the teacher did;
    some of the others still come out right by luck, a missed INCORRECT reads as silence),
    and the share of those the TCG reproduced."""
    if len(points) < 2:
        return
    xs = [100 * x for x, _, _ in points]
    ax.plot(xs, [100 * c for _, c, _ in points], color="grey", linestyle="-.", linewidth=1.5,
            label="recoverable sessions")
    ax.plot(xs, [100 * f for _, _, f in points], color="tab:purple", marker="d", linestyle="-",
            linewidth=1.2, markersize=5, label="tcg, % of recoverable")


def terminal_progress(stream=None) -> Callable[[int, int, str], None]:
    """A one-line counter on `stream` (stderr) that rewrites itself."""
    stream = stream or sys.stderr
    t0 = time.perf_counter()

    def show(done: int, total: int, what: str) -> None:
        end = "\n" if done == total else ""
        line = f"\rexperiments: {done}/{total} rows  {time.perf_counter() - t0:5.1f} s  {what}"
        stream.write(line.ljust(78) + end)
        stream.flush()
    return show
