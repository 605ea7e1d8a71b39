"""A node's perception input without rclpy: messages of its feeds onto its blackboard list.

`ObservationInput` is what the node (`tcg_bt.ros.node`) does with each ``std_msgs/String`` on
``~/observation`` (and ``observation2_topic``): parse it (`tcg_bt.ros.levels`), turn it into
observations with the session's `tcg_bt.ros.streams.Streams`, count what is dropped and why in
the `tcg_bt.ros.session.SessionBook`, and append the rest to the blackboard list the tree's
selector reads. It never raises: a message that cannot be used is counted and warned about
(rate-limited), so no topic can end the node. Times are given (the node stamps each message
with the ROS time of its arrival), so tests drive it with plain numbers.

The blackboard keys of the nodes of one process are kept apart here (`claim_key`): two nodes
never share an observation list.
"""
from __future__ import annotations

from typing import Any, Callable

from ..bt import OBSERVATIONS
from ..errors import InputError
from .levels import Malformed, parse
from .streams import Streams

MAX_QUEUED = 10_000       # observations waiting for a tick; more are dropped and counted
_KEYS: dict[str, str] = {}    # blackboard observation keys in use in this process -> node


def claim_key(wanted: str, node: str) -> str:
    """The blackboard key of `node`'s observations: `wanted`, else the default key when no
    other node of this process has it, else one named after the node. `InputError` when
    another node of this process uses `wanted`."""
    key = wanted or (OBSERVATIONS if _KEYS.get(OBSERVATIONS, node) == node
                     else f"/tcg{node}/observations")
    owner = _KEYS.get(key)
    if owner is not None and owner != node:
        raise InputError(f"blackboard key {key} is already used by node {owner} in this "
                         "process", field="observations_key")
    _KEYS[key] = node
    return key


def release_key(key: str | None, node: str) -> None:
    """`node` no longer uses `key` (a lifecycle cleanup)."""
    if key is not None and _KEYS.get(key) == node:
        del _KEYS[key]


class ObservationInput:
    """The perception input of one node. `book` keeps the counts and says whether a session
    runs; `warn(kind, text)` is a rate-limited warning, `info(text)` a throttled log line.
    `attach` gives it the model and the blackboard list (configure), `begin` a session."""

    def __init__(self, book, warn: Callable[[str, str], None], info: Callable[[str], None],
                 oneshot_duration: float, level_timeout: float) -> None:
        self.book, self.warn, self.info = book, warn, info
        self.oneshot_duration, self.level_timeout = oneshot_duration, level_timeout
        self.model = None
        self.key: str | None = None
        self.bb = None
        self.streams: Streams | None = None
        self.heard: dict[str, str] = {}     # label -> how its last complete response was timed

    # --- the node's life ----------------------------------------------------------------------
    def attach(self, model, key: str, bb) -> None:
        """Configured: the model's transitions are heard, observations go to `bb`'s `key`."""
        self.model, self.key, self.bb = model, key, bb
        bb.set(key, [])

    def detach(self) -> None:
        self.model = self.bb = self.streams = None
        self.key = None
        self.heard.clear()

    def begin(self, now: float) -> None:
        """A session begins at `now`: fresh streams, an empty observation list."""
        self.heard.clear()
        self.streams = Streams(self.model.transitions, self.judge, self.level_timeout,
                               session_start=now)
        self.bb.set(self.key, [])

    def judge(self, label: str) -> float:
        """How long a complete response without timing lasted: its label's median duration in
        the model's perception statistics (never below the gate), else oneshot_duration."""
        perception = getattr(self.model, "perception", None)
        stats = perception.get(label) if perception is not None else None
        return stats.durations[3] if stats is not None and stats.durations[3] > 0 \
            else self.oneshot_duration

    def heard_as(self, label: Any) -> str | None:
        """How the last complete response of `label` was timed, once (for the decision it
        triggered), else None."""
        return self.heard.pop(label, None)

    def next_expiry(self) -> float | None:
        return self.streams.next_expiry() if self.streams is not None else None

    def expire(self, now: float) -> None:
        """End the refreshed level-style labels a feed stopped repeating (level_timeout)."""
        if self.streams is None:
            return
        for obs in self.streams.expire(now):
            self.book.counts["expired"] += 1
            self.post(obs)

    # --- messages -----------------------------------------------------------------------------
    def receive(self, data: Any, t: float, source: str = "observation",
                convention: str = "level") -> None:
        """One perception message's text `data`, arrived at ROS time `t` (never raises:
        anything unexpected is counted and ignored)."""
        try:
            self._receive(data, t, source, convention)
        except Exception as exc:      # noqa: BLE001 - a callback must not end the node
            self.book.counts["malformed"] += 1
            self.warn("malformed", f"ignored observation {data!r:.60}: "
                                   f"{type(exc).__name__}: {exc}")

    def _receive(self, data: Any, t: float, source: str, convention: str) -> None:
        book = self.book
        book.counts["messages"] += 1
        book.last_message_at = t
        if self.model is None:
            book.counts["outside_session"] += 1
            return
        known = self.model.transitions
        try:
            event = parse(data, convention)
            if book.running:
                changes = self.streams.feed(event, t, source)
            else:
                changes = [("unknown", event.label)] if event.label and \
                    event.label not in known and event.kind != "offset" else []
        except Malformed as exc:
            book.counts["malformed"] += 1
            self.warn("malformed", f"ignored malformed observation on {source}: {exc}")
            return
        for ch in changes:
            if isinstance(ch, tuple) and ch[0] == "unknown":
                book.counts["unknown"] += 1
                self.warn("unknown", f"ignored observation {ch[1]}: not a transition of the "
                                     f"model ({', '.join(known)})")
        if not book.running:
            if event.kind != "empty" and (event.label in known or not event.label):
                book.counts["outside_session"] += 1
                self.warn("outside_session", "dropped an observation: no session is running")
            return
        for ch in changes:
            self._change(ch, event, source)

    def _change(self, ch, event, source: str) -> None:
        """One change a message made to its stream, in a session: posted, or (a tuple) why
        not."""
        if isinstance(ch, tuple):
            if ch[0] == "early":
                self.book.counts["outside_session"] += 1
                self.warn("outside_session", f"dropped {ch[1]}: it ended before the session "
                                             "began")
            return
        if event.kind == "complete":
            counts = self.book.counts
            counts["complete"] += 1
            judged = event.start is None and event.duration is None
            self.heard[ch.label] = (f"{ch.label} heard {ch.start:.2f}-{ch.end:.2f} s on "
                                    f"{source}, timing " + ("judged" if judged else "given"))
            if judged:
                counts["judged"] += 1
                self.info(f"{ch.label} on {source}: a complete response without timing, taken "
                          f"as {ch.end - ch.start:.2f} s ending at {ch.end:.3f} (id {ch.id})")
        self.post(ch)

    def post(self, obs) -> None:
        """Append one observation to the blackboard list (at most `MAX_QUEUED` wait)."""
        items = self.bb.get(self.key) if self.bb.exists(self.key) else None
        if not isinstance(items, list):
            items = []
            self.bb.set(self.key, items)
        if len(items) >= MAX_QUEUED:
            self.book.counts["overflow"] += 1
            self.warn("overflow", f"dropped an observation: {MAX_QUEUED} wait for a tick")
            return
        self.book.counts["observations"] += 1
        items.append(obs)
