"""Human leaves: they watch the running robot action and post timed observations.

Any `tcg_bt.protocols.Human` (``new_session(rng)``, ``respond(label, start,
expected_end) -> list[Action]``) is a human here: the generic ones below (`Silent`,
`ScriptedHuman` with a model's own labels, `ReplayHuman` replaying a recorded
demonstration's responses) or the simulated ones of `sim_humans` (a participant, an
inspector; their leaves `SimParticipant` and `SimInspector` live there too, the
library never imports them). When a new robot action appears on ``/tcg/action`` the
leaf asks the human for its responses and posts each one on ``/tcg/observations``
through the same path as real perception: the onset ``Observation(label, start)`` at
the first tick at or after `start`, and the complete ``Observation(label, start, end)``
at the first tick at or after `end`.
The leaf stays RUNNING: put it first in a Parallel with the robot's tree, so the
selector sees what the human did in the same tick; anywhere else it could not run
beside the selector, which `setup` reports.
"""
import heapq
import os
import random
from pathlib import Path
from typing import Any, Iterable, Sequence

import py_trees
from py_trees.common import Access, Status
from py_trees.ports import PortsMixin

from ..clock import Clock
from ..demonstrations import Action, Demonstration
from ..limits import token as quoted
from ..model import TCGModel
from ..observation import Observation
from ..protocols import Human, script_turns
from ..replay import anchored_responses, replay_duration
from .blackboard import ACTION, OBSERVATIONS, ActionInfo


class SimHuman(PortsMixin, py_trees.behaviour.Behaviour):
    """Posts a simulated human's responses to each robot action, on time."""

    INPUT_PORTS: dict = {}
    OUTPUT_PORTS: dict = {}

    def __init__(self, name: str = "human", human: Human | None = None, clock: Clock | None = None,
                 seed: int = 0, action_key: str = ACTION, observations_key: str = OBSERVATIONS,
                 behaviour_class_name: str | None = None):
        super().__init__(name=name, behaviour_class_name=behaviour_class_name)
        self.human = human if human is not None else self.default_human()
        self.clock, self.seed = clock, seed
        self.action_key, self.observations_key = action_key, observations_key
        self.bb = self.attach_blackboard_client(name=f"{name}/human")
        self.bb.register_key(action_key, access=Access.READ)
        self.bb.register_key(observations_key, access=Access.WRITE)
        self.responses: list[Action] = []   # everything the human did, for reports
        self.posted: list[Observation] = []
        self._rng = random.Random(seed)
        self._session: int | None = None
        self._seen: tuple[int, int] | None = None
        self._pending: list[tuple[float, int, Observation]] = []
        self._seq = 0

    def default_human(self) -> Human:
        return Silent()

    def setup(self, **kwargs: Any) -> None:
        """Take the clock from `setup(clock=...)` if none was given; check the leaf can run."""
        if self.clock is None:
            self.clock = kwargs.get("clock")
        if self.clock is None:
            raise ValueError(f"{type(self).__name__} {self.name!r} needs a clock "
                             f"(give clock= to it or to the tree's setup)")
        check_placement(self)

    def initialise(self) -> None:
        self._rng = random.Random(self.seed)
        self._session = self._seen = None
        self._pending, self.responses, self.posted = [], [], []

    def update(self) -> Status:
        if self.clock is None:      # never raise inside a tick: say why, and fail
            self.feedback_message = "no clock: give clock= or call setup(clock=...)"
            return Status.FAILURE
        now = self.clock.now()
        try:                        # one read through the client per tick
            info = self.bb.get(self.action_key)
        except KeyError:
            info = None
        if isinstance(info, ActionInfo) and (info.session, info.index) != self._seen:
            if info.session != self._session:
                self._session = info.session
                self.human.new_session(self._rng)
            self._seen = (info.session, info.index)
            for a in self.human.respond(info.label, info.start, info.expected_end):
                self.responses.append(a)
                self._push(a.start, Observation(a.label, a.start))
                self._push(a.end, Observation(a.label, a.start, a.end))
        self._post_due(now)
        last = self.posted[-1] if self.posted else None
        self.feedback_message = (f"posted {len(self.posted)}, last {last.label}"
                                 f"{' ended' if last.end is not None else ' started'}"
                                 if last else "watching")
        return Status.RUNNING

    def _push(self, t: float, obs: Observation) -> None:
        heapq.heappush(self._pending, (t, self._seq, obs))
        self._seq += 1

    def _post_due(self, now: float) -> None:
        if not self._pending or self._pending[0][0] > now + 1e-9:
            return
        if not self.bb.exists(self.observations_key) or \
                not isinstance(self.bb.get(self.observations_key), list):
            self.bb.set(self.observations_key, [])
        out = self.bb.get(self.observations_key)
        while self._pending and self._pending[0][0] <= now + 1e-9:
            obs = heapq.heappop(self._pending)[2]
            out.append(obs)
            self.posted.append(obs)


class ReplayHuman:
    """A recorded demonstration's responses, re-timed from the k-th robot action's real start.

    The same anchoring as the validation replay (`tcg_bt.replay.anchored_responses`),
    so a tree run and `replay_one` see the same human.
    """

    def __init__(self, demo: Demonstration, tolerance: float = 0.05):
        self.demo = demo
        self.anchored = anchored_responses(demo, tolerance)
        self.k = 0

    def new_session(self, rng: random.Random) -> None:
        self.k = 0

    def durations(self, model: TCGModel) -> Any:
        """How long each robot action lasts in a replay of this recording (`recorded_durations`):
        give it to a `SimExecutor`, so the robot acts as long as the recorded robot did."""
        return recorded_durations(self.demo, model)

    def respond(self, label: str, start: float, expected_end: float) -> list[Action]:
        out = []
        for lab, s, e in self.anchored.get(self.k, ()):
            s = max(start + s, start)
            out.append(Action(lab, s, max(start + e, s), True))
        self.k += 1
        return out


def recorded_durations(demo: Demonstration, model: TCGModel) -> Any:
    """Durations as the validation replay takes them: the recorded one when the label agrees."""
    def duration(command: Any) -> float:
        k = -1 if command.index is None else command.index
        return replay_duration(model, demo, k, command.action)
    return duration


def check_placement(leaf: py_trees.behaviour.Behaviour) -> None:
    """A human leaf runs beside the selector only under a Parallel they share: anywhere
    else (a Sequence after the selector, a Selector before it...) it would never be
    ticked while the session runs, or would block it. A `ValueError` saying so."""
    from .selector import TCGSelector
    root = leaf
    while root.parent is not None:
        root = root.parent
    selectors = [n for n in root.iterate() if isinstance(n, TCGSelector)]
    if not selectors:
        return            # a human alone (a test of the leaf itself): nothing to run beside
    mine = set()
    node = leaf.parent
    while node is not None:
        mine.add(node)
        node = node.parent
    for sel in selectors:
        node = sel.parent
        while node is not None and node not in mine:
            node = node.parent
        if isinstance(node, py_trees.composites.Parallel):
            return
    raise ValueError(f"human leaf {leaf.name!r} cannot run beside the TCGSelector "
                     f"{selectors[0].name!r}: put both under one Parallel, the human first "
                     f"(e.g. Parallel(policy=SuccessOnOne, children=[human, tcg]))")


class Silent:
    """A human who never responds."""

    def new_session(self, rng: random.Random) -> None:
        pass

    def respond(self, label: str, start: float, expected_end: float) -> list[Action]:
        return []


TIMINGS = ("after", "overlap", "during")


class ScriptedHuman:
    """A scripted human for any model: one turn per robot action that a response can follow.

    The script is a comma-separated list of turns, ``LABEL@after|overlap|during`` or
    ``silent`` (timing defaults to ``after``), with the model's own transition labels
    (any case: ``correct`` is ``CORRECT``). A turn is consumed by each robot action the
    model has a response-triggered edge from (the ones a human answers); later turns
    are silent. Timings are fixed and relative to the robot action's expected end ``e``
    (duration ``d``): after: ``[e + 0.5, e + 1.3]``; overlap: ``[e - 0.4 d, e + 0.5]``
    (at most 0.4 s before the end); during: ``[s + 0.25 d, e - 0.25 d]``.
    """

    def __init__(self, script: str | Sequence[tuple[str, str | None]], model: TCGModel):
        if isinstance(model, (str, Path)):
            raise TypeError(f"ScriptedHuman needs a TCGModel, got the path {str(model)!r}: "
                            f"load it first with tcg_bt.load_model(path)")
        self.labels = {t.lower(): t for t in model.transitions}
        self.answered = {e.origin for e in model.edges if e.trigger in model.transitions}
        self.turns = parse_turns(script, model.transitions) if isinstance(script, str) \
            else [tuple(t) for t in script]
        self.turn = 0
        self._counts: dict[str, int] = {}

    def new_session(self, rng: random.Random) -> None:
        self.turn, self._counts = 0, {}

    def respond(self, label: str, start: float, expected_end: float) -> list[Action]:
        if label not in self.answered:
            return []
        label_out, timing = self.turns[self.turn] if self.turn < len(self.turns) else ("silent", None)
        self.turn += 1
        if label_out == "silent":
            return []
        d = max(expected_end - start, 0.0)
        if timing == "during" and d > 0.2:
            s, e = start + 0.25 * d, expected_end - 0.25 * d
        elif timing in ("overlap", "during"):
            s, e = expected_end - min(0.4, 0.4 * d), expected_end + 0.5
        else:
            s, e = expected_end + 0.5, expected_end + 1.3
        k = self._counts.get(label_out, 0)
        self._counts[label_out] = k + 1
        return [Action(label_out, round(s, 3), round(e, 3), True, k)]


def parse_turns(script: str, transitions: Iterable[str]) -> list[tuple[str, str | None]]:
    """``"incorrect, silent, correct@overlap"`` -> [(label, timing) | ("silent", None)], with
    the labels matched to `transitions` whatever their case; a `ValueError` names a bad turn."""
    labels = {t.lower(): t for t in transitions}
    turns: list[tuple[str, str | None]] = []
    for i, name, timing, token in script_turns(script):
        timing = timing.lower()
        if name.lower() == "silent":
            if timing:
                raise ValueError(f"turn {i}: silence has no timing ({token!r})")
            turns.append(("silent", None))
            continue
        if name.lower() not in labels:
            raise ValueError(f"turn {i}: unknown response {quoted(name)}, expected silent or one of "
                             f"{', '.join(labels.values())}")
        timing = timing or "after"
        if timing not in TIMINGS:
            raise ValueError(f"turn {i}: unknown timing {quoted(timing)}, expected one of {TIMINGS}")
        turns.append((labels[name.lower()], timing))
    return turns


class RecordedHumans:
    """The human of recorded demonstrations: session n replays demonstration n's responses
    (cycling), re-timed from each robot action's real start like `ReplayHuman`."""

    def __init__(self, demos: Sequence[Demonstration], tolerance: float = 0.05):
        if not demos:
            raise ValueError("no demonstrations to replay the responses of")
        self.humans = [ReplayHuman(d, tolerance) for d in demos]
        self.session = -1

    def new_session(self, rng: random.Random) -> None:
        self.session += 1
        self.current.new_session(rng)

    @property
    def current(self) -> "ReplayHuman":
        return self.humans[max(self.session, 0) % len(self.humans)]

    def respond(self, label: str, start: float, expected_end: float) -> list[Action]:
        return self.current.respond(label, start, expected_end)

    def durations(self, model: TCGModel) -> Any:
        """The robot's durations of the same replay (`tcg_bt.replay.replay_duration`): the k-th
        action of session n lasts as long as demonstration n's k-th robot action when the labels
        agree, else the model's mean. For a `SimExecutor` shared by the tree's robot leaves;
        a command of index 0 begins the next session, as the responses do."""
        return _SessionDurations(self, model)


class _SessionDurations:
    """`RecordedHumans.durations`: callable(command) -> seconds, one recording per session."""

    def __init__(self, humans: RecordedHumans, model: TCGModel):
        self.humans, self.model = humans, model
        self.session = -1
        self.robot = [h.demo.robot_actions for h in humans.humans]

    def __call__(self, command: Any) -> float:
        k = -1 if command.index is None else command.index
        if k == 0 or self.session < 0:
            self.session += 1
        n = self.session % len(self.robot)
        return replay_duration(self.model, self.humans.humans[n].demo, k, command.action,
                               self.robot[n])


def human_for_model(spec: str | None, model: TCGModel) -> Human | None:
    """`--human` for any model: ``none``/``silent``; a file or folder of demonstrations
    (their responses replayed); else a script of turns with the model's own labels.
    ``random`` needs a simulated human of a known task, so it is an error here."""
    spec = "" if spec is None else spec
    low = spec.strip().lower()
    if low in ("none", "silent"):
        return Silent() if low == "silent" else None
    if spec.strip() and os.path.exists(spec):
        from ..demonstrations import read_demonstrations
        from ..errors import InputError
        try:
            demos, _ = read_demonstrations([spec], model.transitions)
        except InputError as exc:      # recordings in which no response happens are fine
            if "never occurs" not in exc.reason:
                raise
            demos, _ = read_demonstrations([spec])
            trans = set(model.transitions)
            demos = [Demonstration(d.name, [a._replace(transition=a.label in trans)
                                            for a in d.actions], d.source) for d in demos]
        labels = set(model.actions)
        if not any(a.label in labels for d in demos for a in d.robot_actions):
            raise ValueError(f"{spec}: model and demonstrations do not match (the recordings' "
                             f"robot actions are not the model's {', '.join(model.actions)})")
        return RecordedHumans(demos, model.tolerance)
    if low == "random":
        raise ValueError("a random human exists only for the simulated tasks; give a script "
                         f"of turns (LABEL@after|overlap|during or silent; labels "
                         f"{', '.join(model.transitions)}), a demonstrations file or folder, "
                         f"or none")
    return ScriptedHuman(spec, model)

