"""Robot-action leaves (NAO utterances, Sawyer motions) with pluggable executors.

A leaf turns its action into a `Command` and hands it to an `Executor`, which
does the acting without blocking the tick: `start` sends it, `poll` says
RUNNING / SUCCESS / FAILURE, `cancel` stops it when the tree preempts the leaf.

* `SimExecutor` takes a duration on the tree's clock: the leaf's configured
  duration, else the TCG model's mean duration of the action (published by the
  TCGSelector on ``/tcg/action``), so simulated runs last as the demonstrations did.
* `RobotExecutor` is where a real robot plugs in; subclass it (see its docstring).

One executor may be shared by several leaves: the TCG runs one action at a time.
No ``from __future__`` annotations: the XML parser reads the runtime type hints.
"""
import dataclasses
import math
from typing import Any, Callable

import py_trees
from py_trees.common import Access, Status
from py_trees.ports import PortsMixin

from ..clock import Clock
from ..model import TCGModel
from ..protocols import Command, Executor
from .blackboard import ACTION, ActionInfo

# NAO_ACTIONS: label -> (phrase, gesture); SAWYER_MOTIONS: label -> motion; from the tasks
from ..tasks import DEFAULT_DURATION, NAO_ACTIONS, SAWYER_MOTIONS  # noqa: F401


class SimExecutor:
    """A simulated robot: each command takes its duration on the clock, then succeeds.

    `duration` overrides the command's: a number, a {label: seconds} dict, or a
    callable(command) -> seconds (e.g. recorded durations for replays); `time_scale`
    multiplies it (the ROS node's ``executor:=sim``). `pending` is when the running
    command ends (for a caller that schedules its next tick). `log` keeps (label, start,
    end or None) of the last `log_size` commands (None: all of them).
    """

    reason: str | None = None       # a simulated command never fails

    def __init__(self, duration: float | dict | Callable[[Command], float] | None = None,
                 time_scale: float = 1.0, log_size: int | None = None):
        self.duration = duration
        self.time_scale = time_scale
        self.log_size = log_size
        self.log: list[list[Any]] = []
        self._end: float | None = None
        self.ended_at: float | None = None

    @property
    def pending(self) -> float | None:
        return self._end

    def _seconds(self, command: Command) -> float:
        d = self.duration
        if callable(d):
            return float(d(command))
        if isinstance(d, dict):
            return float(d.get(command.action, command.duration))
        return command.duration if d is None else float(d)

    def start(self, command: Command, now: float) -> None:
        self._end = now + max(0.0, self._seconds(command)) * self.time_scale
        self.log.append([command.action, now, None])
        if self.log_size is not None and len(self.log) > self.log_size:
            del self.log[:len(self.log) - self.log_size]

    def poll(self, now: float) -> Status:
        if self._end is None:
            return Status.FAILURE
        if now + 1e-9 >= self._end:
            self.ended_at, self._end = self._end, None
            if self.log:
                self.log[-1][2] = now
            return Status.SUCCESS
        return Status.RUNNING

    def cancel(self, now: float) -> None:
        self._end = None


class RobotExecutor:
    """The place for a real robot: subclass and implement the three calls without blocking.

    NAO (naoqi): in `start`, ``self.future = ALAnimatedSpeech.say(command.phrase, {...},
    _async=True)`` with the gesture as an animation tag; `poll` returns RUNNING
    until ``future.isFinished()``, then SUCCESS (FAILURE on ``future.hasError()``);
    `cancel` calls ``future.cancel()``. Sawyer (intera / ROS): send the named motion's
    trajectory with ``wait_for_result=False`` in `start`, map the action client's goal
    state in `poll`, and stop the trajectory in `cancel`. A ROS action client works
    the same way. Never sleep or wait in these methods: the tree ticks on.
    """

    def start(self, command: Command, now: float) -> None:
        raise NotImplementedError(f"{type(self).__name__}.start: connect the robot here")

    def poll(self, now: float) -> Status:
        raise NotImplementedError(f"{type(self).__name__}.poll: report the robot's progress here")

    def cancel(self, now: float) -> None:
        raise NotImplementedError(f"{type(self).__name__}.cancel: stop the robot here")


class RobotAction(PortsMixin, py_trees.behaviour.Behaviour):
    """One robot action: RUNNING while its executor acts, then the executor's verdict."""

    INPUT_PORTS: dict = {}
    OUTPUT_PORTS: dict = {}
    ROBOT = "robot"

    def __init__(self, name: str = "", action: str = "", clock: Clock | None = None,
                 executor: Executor | None = None, duration: float | None = None,
                 model: TCGModel | None = None, action_key: str = ACTION,
                 behaviour_class_name: str | None = None):
        action = action or name.rsplit(".", 1)[-1]
        if not action:
            raise ValueError(f"{type(self).__name__} needs an action label")
        if duration is not None and (isinstance(duration, bool) or not isinstance(duration, (int, float))
                                     or not 0 <= duration < math.inf):
            # NaN (an XML duration="nan") would make the action end at once, without a word
            raise ValueError(f"{type(self).__name__} {action!r}: duration must be a finite number "
                             f"of seconds >= 0, got {duration!r}")
        super().__init__(name=name or action, behaviour_class_name=behaviour_class_name)
        self.action = self.tcg_action = action
        self.clock, self.duration, self.model = clock, duration, model
        self._own_executor = executor is None      # setup(executor=...) may replace the default
        self.executor = executor if executor is not None else SimExecutor()
        self.action_key = action_key
        self.bb = self.attach_blackboard_client(name=f"{self.name}/action")
        self.bb.register_key(action_key, access=Access.WRITE)
        self.command: Command | None = None
        self.ended_at: float | None = None    # the executor's own end time, when it has one

    def details(self) -> dict[str, Any]:
        """The command's robot-specific fields (phrase, gesture, motion)."""
        return {}

    def setup(self, **kwargs: Any) -> None:
        """Infrastructure handed over by the tree's setup: ``clock=``, ``model=``, ``executor=``
        (each used only where the constructor was not given one)."""
        if self.clock is None:
            self.clock = kwargs.get("clock")
        if self.model is None:
            self.model = kwargs.get("model")
        if self._own_executor and kwargs.get("executor") is not None:
            self.executor, self._own_executor = kwargs["executor"], False
        if self.clock is None:
            raise ValueError(f"{type(self).__name__} {self.action!r} needs a clock: give clock= "
                             f"or set the tree up with setup(clock=...)")

    def _info(self) -> ActionInfo | None:
        info = self.bb.get(self.action_key) if self.bb.exists(self.action_key) else None
        return info if isinstance(info, ActionInfo) and info.label == self.action \
            and info.end is None else None

    def initialise(self) -> None:
        """Send the command; refine the published expected end with this leaf's duration."""
        if self.clock is None:
            return                # not set up: update() fails with a message
        now = self.clock.now()
        info = self._info()
        if self.duration is not None:
            duration = float(self.duration)
        elif info is not None:
            duration = info.expected_end - info.start
        elif self.model is not None and self.action in self.model.nodes:
            duration = self.model.nodes[self.action].duration
        else:
            duration = DEFAULT_DURATION
        self.command = Command(self.action, self.ROBOT, duration=duration,
                               index=None if info is None else info.index, **self.details())
        self.executor.start(self.command, now)
        if info is not None and self.duration is not None:
            self.bb.set(self.action_key, dataclasses.replace(info, expected_end=info.start + duration))

    def update(self) -> Status:
        if self.clock is None or self.command is None:
            self.feedback_message = "not set up: no clock (give clock= or setup(clock=...))"
            return Status.FAILURE
        status = self.executor.poll(self.clock.now())
        if status != Status.RUNNING:
            self.ended_at = getattr(self.executor, "ended_at", None)
        self.feedback_message = self.describe() + ("" if status == Status.RUNNING else " done")
        return status

    def terminate(self, new_status: Status) -> None:
        """Preempted while acting: tell the executor to stop the robot."""
        if new_status == Status.INVALID and self.status == Status.RUNNING:
            self.executor.cancel(self.clock.now())

    def describe(self) -> str:
        return self.action


class NaoAction(RobotAction):
    """A NAO utterance with its gesture (COMMAND, PROMPT, REWARD, ABORT or your own phrase)."""

    ROBOT = "nao"

    def __init__(self, name: str = "", action: str = "", clock: Clock | None = None,
                 executor: Executor | None = None, duration: float | None = None,
                 model: TCGModel | None = None, phrase: str | None = None,
                 gesture: str | None = None, object: str = "ball", action_key: str = ACTION,
                 behaviour_class_name: str | None = None):
        super().__init__(name, action, clock, executor, duration, model, action_key,
                         behaviour_class_name)
        default = NAO_ACTIONS.get(self.action)
        if default is None and phrase is None:
            raise ValueError(f"NaoAction {self.action!r}: no default phrase; give phrase= "
                             f"(defaults exist for {', '.join(NAO_ACTIONS)})")
        self.phrase = (phrase or default[0]).format(object=object)
        self.gesture = gesture or (default[1] if default else None)

    def details(self) -> dict[str, Any]:
        return {"phrase": self.phrase, "gesture": self.gesture}

    def describe(self) -> str:
        return f'say "{self.phrase}" + {self.gesture}'


class SawyerAction(RobotAction):
    """A Sawyer motion (PICK, P_DQA, P_SQA, P_BOX or your own motion name)."""

    ROBOT = "sawyer"

    def __init__(self, name: str = "", action: str = "", clock: Clock | None = None,
                 executor: Executor | None = None, duration: float | None = None,
                 model: TCGModel | None = None, motion: str | None = None,
                 action_key: str = ACTION, behaviour_class_name: str | None = None):
        super().__init__(name, action, clock, executor, duration, model, action_key,
                         behaviour_class_name)
        self.motion = motion or SAWYER_MOTIONS.get(self.action)
        if self.motion is None:
            raise ValueError(f"SawyerAction {self.action!r}: no default motion; give motion= "
                             f"(defaults exist for {', '.join(SAWYER_MOTIONS)})")

    def details(self) -> dict[str, Any]:
        return {"motion": self.motion}

    def describe(self) -> str:
        return f"motion {self.motion}"
