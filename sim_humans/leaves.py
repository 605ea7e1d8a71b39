"""The simulated humans' py_trees leaves, and the simulated human of each task by name.

They live here, beside the humans, because the library never imports `sim_humans`:
`tcg_bt.bt.SimHuman` is the generic leaf (any `tcg_bt.protocols.Human`);
`SimParticipant`, `SimInspector` and `SimReceiver` add a default human built from a
`script` string, for XML trees (``<SimParticipant script="incorrect, correct@overlap"/>``),
registered with the XML loader when this module is imported. They are one class,
`ScriptedSimHuman`, and differ only in their default name and the function making the
human. `human_for(task, spec)` is what `tcg-bt run --human` means for a simulated task;
a new simulated task adds one entry to `HUMANS`.
"""
from typing import Any, Callable

from tcg_bt.bt.humans import SimHuman
from tcg_bt.bt.blackboard import ACTION, OBSERVATIONS
from tcg_bt.bt.xml_trees import register_behaviour
from tcg_bt.clock import Clock
from tcg_bt.files import token as quoted
from tcg_bt.protocols import Human

from .inspector import Inspector
from .participant import Participant
from .receiver import Receiver


def participant(script: str | None = "random") -> Participant:
    """A `Participant`: random for "random"/None, else scripted."""
    if script is None or script.strip().lower() == "random":
        return Participant()
    return Participant.scripted(script)


def inspector(script: str | None = "random") -> Inspector:
    """An `Inspector`: random for "random"/None, else scripted inspections "5, 2.5, 0.4:12"."""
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
            raise ValueError(f"inspection {quoted(raw)}: expected a duration or delay:duration "
                             f"in seconds") from None
    return Inspector.scripted(items)


def receiver(script: str | None = "random") -> Receiver:
    """A handover `Receiver`: random for "random"/None, else scripted ("reach@during, none")."""
    if script is None or script.strip().lower() == "random":
        return Receiver()
    return Receiver.scripted(script)


# No `from __future__ import annotations` here: the XML parser reads the runtime type hints.
class ScriptedSimHuman(SimHuman):
    """A simulated human's leaf whose default human its class's `make(script)` builds; the
    three below differ only in their default name and in `make`. `script` is "random" or
    a script of the human's turns."""

    default_name = "human"
    make: Callable[[str | None], Human]     # script -> the default human: each leaf class sets it

    def __init__(self, name: str = "", human: Human | None = None,
                 clock: Clock | None = None, seed: int = 0, script: str = "random",
                 action_key: str = ACTION, observations_key: str = OBSERVATIONS,
                 behaviour_class_name: str | None = None):
        self.script = script
        super().__init__(name or self.default_name, human, clock, seed, action_key,
                         observations_key, behaviour_class_name)

    def default_human(self) -> Human:
        return type(self).make(self.script)


class SimParticipant(ScriptedSimHuman):
    """The object-naming participant; `script` like "incorrect, silent, correct@overlap" or "random"."""

    default_name, make = "participant", staticmethod(participant)


class SimInspector(ScriptedSimHuman):
    """The packaging inspector; `script` like "5, 2.5, 0.4:12" (durations or delay:duration)."""

    default_name, make = "inspector", staticmethod(inspector)


class SimReceiver(ScriptedSimHuman):
    """The handover receiver; `script` like "reach@during, none, reach@after" or "random"."""

    default_name, make = "receiver", staticmethod(receiver)


# task -> (its leaf class, script -> human); a new simulated task adds one entry
HUMANS: dict[str, tuple[type[SimHuman], Callable[[str | None], Human]]] = {
    "object_naming": (SimParticipant, participant),
    "packaging": (SimInspector, inspector),
    "handover": (SimReceiver, receiver),
}


def human_for(task: str, spec: str | None = "random") -> Human | None:
    """`--human` for a simulated task: "random" (default), "none", or a script of its human."""
    spec = "random" if spec is None else spec
    if spec.strip().lower() == "none":
        return None
    if task not in HUMANS:
        raise KeyError(f"no simulated human for task {task!r} (known: {', '.join(HUMANS)})")
    return HUMANS[task][1](spec)


for _tag, _cls in (("SimParticipant", SimParticipant), ("SimInspector", SimInspector),
                   ("SimReceiver", SimReceiver)):
    register_behaviour(_tag, _cls, bind=("clock", "seed", "human"))

__all__ = ["HUMANS", "ScriptedSimHuman", "SimInspector", "SimParticipant", "SimReceiver", "human_for",
           "inspector", "participant", "receiver"]
