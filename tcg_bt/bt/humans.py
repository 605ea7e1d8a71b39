"""Simulated-human leaves: they watch the running robot action and post timed observations.

Any object with ``new_session(rng)`` and ``respond(label, start, expected_end) ->
list[Action]`` is a human here: `sim_humans.Participant`, `sim_humans.Inspector`,
or `ReplayHuman` (a recorded demonstration's responses). When a new robot action
appears on ``/tcg/action`` the leaf asks the human for its responses and posts each
one on ``/tcg/observations`` through the same path as real perception: the onset
``Observation(label, start)`` at the first tick at or after `start`, and the
complete ``Observation(label, start, end)`` at the first tick at or after `end`.
The leaf stays RUNNING: put it first in a Parallel with the robot's tree, so the
selector sees what the human did in the same tick.
"""
import heapq
import random
from typing import Any

import py_trees
from py_trees.common import Access, Status
from py_trees.ports import PortsMixin

from ..demonstrations import Action, Demonstration
from ..observation import Observation
from ..replay import anchored_responses, replay_duration
from .selector import ACTION, OBSERVATIONS, ActionInfo


class SimHuman(PortsMixin, py_trees.behaviour.Behaviour):
    """Posts a simulated human's responses to each robot action, on time."""

    INPUT_PORTS: dict = {}
    OUTPUT_PORTS: dict = {}

    def __init__(self, name: str = "human", human: Any = None, clock: Any = None, seed: int = 0,
                 action_key: str = ACTION, observations_key: str = OBSERVATIONS,
                 behaviour_class_name: str | None = None):
        if clock is None:
            raise ValueError(f"{type(self).__name__} {name!r} needs a clock")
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

    def default_human(self) -> Any:
        return Silent()

    def initialise(self) -> None:
        self._rng = random.Random(self.seed)
        self._session = self._seen = None
        self._pending, self.responses, self.posted = [], [], []

    def update(self) -> Status:
        now = self.clock.now()
        info = self.bb.get(self.action_key) if self.bb.exists(self.action_key) else None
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


class SimParticipant(SimHuman):
    """The object-naming participant; `script` like "incorrect, silent, correct@overlap" or "random"."""

    def __init__(self, name: str = "participant", human: Any = None, clock: Any = None,
                 seed: int = 0, script: str = "random", action_key: str = ACTION,
                 observations_key: str = OBSERVATIONS, behaviour_class_name: str | None = None):
        self.script = script
        super().__init__(name, human, clock, seed, action_key, observations_key,
                         behaviour_class_name)

    def default_human(self) -> Any:
        return participant(self.script)


class SimInspector(SimHuman):
    """The packaging inspector; `script` like "5, 2.5, 0.4:12" (durations or delay:duration)."""

    def __init__(self, name: str = "inspector", human: Any = None, clock: Any = None,
                 seed: int = 0, script: str = "random", action_key: str = ACTION,
                 observations_key: str = OBSERVATIONS, behaviour_class_name: str | None = None):
        self.script = script
        super().__init__(name, human, clock, seed, action_key, observations_key,
                         behaviour_class_name)

    def default_human(self) -> Any:
        return inspector(self.script)


def participant(script: str | None = "random") -> Any:
    """A `sim_humans.Participant`: random for "random"/None, else scripted."""
    from sim_humans.participant import Participant
    if script is None or script.strip().lower() == "random":
        return Participant()
    return Participant.scripted(script)


def inspector(script: str | None = "random") -> Any:
    """A `sim_humans.Inspector`: random for "random"/None, else scripted inspections."""
    from sim_humans.inspector import Inspector
    if script is None or script.strip().lower() == "random":
        return Inspector()
    items: list[Any] = []
    for raw in script.split(","):
        raw = raw.strip()
        if not raw:
            continue
        try:
            delay, sep, dur = raw.partition(":")
            items.append((float(delay), float(dur)) if sep else float(delay))
        except ValueError:
            raise ValueError(f"inspection {raw!r}: expected a duration or delay:duration "
                             f"in seconds") from None
    return Inspector.scripted(items)


class Silent:
    """A human who never responds."""

    def new_session(self, rng: random.Random) -> None:
        pass

    def respond(self, label: str, start: float, expected_end: float) -> list[Action]:
        return []


class ReplayHuman:
    """A recorded demonstration's responses, re-timed from the k-th robot action's real start.

    The same anchoring as the validation replay (`tcg_bt.replay.anchored_responses`),
    so a tree run and `replay_one` see the same human.
    """

    def __init__(self, demo: Demonstration, tolerance: float = 0.05):
        self.anchored = anchored_responses(demo, tolerance)
        self.k = 0

    def new_session(self, rng: random.Random) -> None:
        self.k = 0

    def respond(self, label: str, start: float, expected_end: float) -> list[Action]:
        out = []
        for lab, s, e in self.anchored.get(self.k, ()):
            s = max(start + s, start)
            out.append(Action(lab, s, max(start + e, s), True))
        self.k += 1
        return out


def recorded_durations(demo: Demonstration, model: Any) -> Any:
    """Durations as the validation replay takes them: the recorded one when the label agrees."""
    def duration(command: Any) -> float:
        k = -1 if command.index is None else command.index
        return replay_duration(model, demo, k, command.action)
    return duration
