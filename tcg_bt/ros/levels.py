"""Action feeds on `std_msgs/String` topics: level-style messages and explicit events.

This module needs neither rclpy nor rosbags: the node (`tcg_bt.ros.node`) and the
rosbag2 reader (`tcg_bt.ros.bags`) share it, so a live topic and a recording of
the same topic mean exactly the same thing.

Message forms (``data`` of a `std_msgs/String`, surrounding white space ignored):

``LABEL``
    level-style: LABEL is going on now. Repeating it (a feed that publishes at a
    rate) continues the same action; a different label ends the current one and
    starts the new one at the same instant.
``""`` (empty)
    level-style: nothing is going on; whatever was going on ends now.
``+LABEL`` / ``-LABEL``
    explicit onset / offset of LABEL; explicit actions may overlap each other.
``{"label": "LABEL", "event": "onset" | "offset", "confidence": 0.9}``
    the same as JSON, with an optional confidence in [0, 1].
``{"label": "LABEL", "start": S, "end": E}``
    a *complete* response (an utterance a speech recogniser reports once, after it
    ended) with its real timing in seconds of the node's ROS clock (with
    ``use_sim_time``, of ``/clock``): E >= S >= 0.
``{"label": "LABEL", "duration": D, "age": A}``
    a complete response with its timing relative to the message's arrival: it ended
    A seconds before (``age``, default 0) and lasted D seconds.
``{"label": "LABEL", "event": "complete"}``
    a complete response without timing (``kind="complete"``, no start, end or
    duration): the node judges its duration (`tcg_bt.ros.node`: the label's median
    in the model's perception statistics, else ``oneshot_duration``), ending at arrival.

Every JSON form may also carry ``"id"`` (a string or an integer: which onset an offset
closes, so two tracks of one label may overlap) and ``"source"`` (a label-like name:
speech, vision; each source has a stream state of its own, so a vision ``""`` never ends
a speech response). Other fields are refused (`Malformed`).

A topic's *convention* says what a bare ``LABEL`` means: ``level`` (above, the default)
or ``oneshot``: each ``LABEL`` is a complete response ending at arrival (a recogniser's
one result per utterance; repeating it is a second response), and ``""`` means nothing.
``+LABEL``, ``-LABEL`` and JSON mean the same under both conventions.

Anything else (invalid JSON, a missing or non-string label, an unknown event, a
label with white space or control characters, an offset without an onset) is
`Malformed`: the caller logs it and ignores it. Parsing never raises anything
else: messages are at most `MAX_MESSAGE` characters and JSON at most
`MAX_DEPTH` levels deep (checked before `json.loads`, which would recurse).

`LevelTracker` keeps state only for labels it is told are known: an unknown
label is reported (``("unknown", label, t)``) and never stored, so a feed of
ever-new labels cannot grow it.
"""
from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass

LABEL = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.:/-]{0,127}$")
MAX_MESSAGE = 4096
MAX_DEPTH = 4             # the documented JSON form is one flat object


class Malformed(ValueError):
    """A message that is not one of the documented forms; str(exc) says why."""


CONVENTIONS = ("level", "oneshot")
JSON_FIELDS = ("label", "event", "confidence", "id", "source", "start", "end", "duration", "age")
MAX_TIME = 1e12           # s: a start, end, duration or age beyond this is malformed


@dataclass(frozen=True)
class Event:
    """One parsed message. kind: "level" (label, possibly ""), "onset", "offset",
    "complete" (a whole response: `start`/`end` absolute, or `duration`/`age` relative to
    arrival, or none of them: the receiver judges the duration) or "empty" (``""`` on a
    one-shot topic: nothing). `ident` and `source` as the JSON ``id`` and ``source``."""

    kind: str
    label: str
    confidence: float | None = None
    ident: str | int | None = None
    source: str | None = None
    start: float | None = None
    end: float | None = None
    duration: float | None = None
    age: float | None = None


def _label(label: object, raw: str) -> str:
    if not isinstance(label, str) or not LABEL.match(label):
        raise Malformed(f"not a valid action label: {label!r} in {_short(raw)}")
    return label


def _short(raw: str, n: int = 60) -> str:
    return repr(raw if len(raw) <= n else raw[:n] + "...")


def _depth(text: str) -> int:
    """The deepest nesting of [ and { outside JSON strings (a bound, not a validation)."""
    depth = deepest = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    return deepest


def _time(obj: dict, name: str) -> float | None:
    v = obj.get(name)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
            or not 0.0 <= v <= MAX_TIME:
        raise Malformed(f"{name} must be a number of seconds >= 0, got {v!r}")
    return float(v)


def parse(data: object, convention: str = "level") -> Event:
    """Parse the `data` of one message (see the module docstring) on a topic of this
    `convention` (level or oneshot); raises `Malformed`."""
    if not isinstance(data, str):
        raise Malformed(f"expected a string, got {type(data).__name__}")
    if len(data) > MAX_MESSAGE:
        raise Malformed(f"message of {len(data)} characters (at most {MAX_MESSAGE})")
    text = data.strip()
    if not text:
        return Event("empty" if convention == "oneshot" else "level", "")
    if text[0] == "{":
        return _json_event(_json_object(text), text)
    if text[0] in "+-":
        return Event("onset" if text[0] == "+" else "offset", _label(text[1:].strip(), text))
    return Event("complete" if convention == "oneshot" else "level", _label(text, text))


def _json_object(text: str) -> dict:
    """The JSON object of a message, within the depth bound and with known fields only."""
    if _depth(text) > MAX_DEPTH:
        raise Malformed(f"JSON nested deeper than {MAX_DEPTH} levels in {_short(text)}")
    try:
        obj = json.loads(text)
    except RecursionError:
        raise Malformed(f"JSON nested too deeply in {_short(text)}") from None
    except ValueError as exc:
        raise Malformed(f"invalid JSON ({exc.msg}) in {_short(text)}") from None
    if not isinstance(obj, dict):
        raise Malformed(f"JSON event must be an object: {_short(text)}")
    unknown = set(obj) - set(JSON_FIELDS)
    if unknown:
        raise Malformed(f"unknown JSON fields {sorted(unknown)} in {_short(text)} "
                        f"(known: {', '.join(JSON_FIELDS)})")
    return obj


def _json_event(obj: dict, text: str) -> Event:
    """The event of a JSON message: each field checked (label, confidence, id, source, the
    timing of a complete response)."""
    label = _label(obj.get("label"), text)
    conf = obj.get("confidence")
    if conf is not None:
        if isinstance(conf, bool) or not isinstance(conf, (int, float)) \
                or not math.isfinite(conf) or not 0.0 <= conf <= 1.0:
            raise Malformed(f"confidence must be a number in [0, 1], got {conf!r}")
        conf = float(conf)
    ident = obj.get("id")
    if ident is not None and (isinstance(ident, bool) or not isinstance(ident, (str, int))
                              or isinstance(ident, str) and len(ident) > 128
                              or isinstance(ident, int) and abs(ident) >= 2 ** 63):
        raise Malformed(f"id must be a string (at most 128 characters) or an integer, "
                        f"got {_short(repr(ident))}")
    source = obj.get("source")
    if source is not None and (not isinstance(source, str) or not LABEL.match(source)):
        raise Malformed(f"source must be a name such as speech or vision, got {source!r}")
    start, end, duration, age = (_time(obj, k) for k in ("start", "end", "duration", "age"))
    timed = any(v is not None for v in (start, end, duration, age))
    event = obj.get("event", "complete" if timed else None)
    if event not in ("onset", "offset", "complete"):
        raise Malformed(f"JSON event must be 'onset', 'offset' or 'complete' (or give start "
                        f"and end, or duration), got {event!r}")
    if timed:
        _check_timing(event, start, end, duration, age)
    return Event(event, label, conf, ident, source, start, end, duration, age)


def _check_timing(event: str, start, end, duration, age) -> None:
    """A complete response gives start and end (ROS time), or duration (and age)."""
    if event != "complete":
        raise Malformed(f"start, end, duration and age belong to a complete response "
                        f"(event 'complete'), not to an {event}")
    absolute, relative = (start, end) != (None, None), (duration, age) != (None, None)
    if absolute and relative:
        raise Malformed("give either start and end (ROS time) or duration and age "
                        "(before arrival), not both")
    if absolute and (start is None or end is None):
        raise Malformed("a complete response with ROS times needs both start and end")
    if absolute and end < start:
        raise Malformed(f"end {end!r} is before start {start!r}")
    if relative and duration is None:
        raise Malformed("age needs a duration (how long the response lasted)")


class LevelTracker:
    """Turns events into (label, start, end) intervals; time is whatever the caller gives.

    `feed` returns the changes the event caused: ``("onset", label, t)`` and
    ``("offset", label, start, t)`` tuples, in order. Raises `Malformed` for an
    offset of an action that is not going on, and for the events it does not track
    (``complete``, ``empty``: the node posts those itself, a recording has none).

    With `known` (a collection of labels), any other label is reported once per
    onset as ``("unknown", label, t)`` and not stored: its offsets are ignored, and
    a level-style unknown label ends what was going on (one thing at a time) and is
    remembered only as the one current level label, so its repeats are not new.

    A level-style label that has been repeated (a feed at a rate) is *refreshed*: `expire`
    ends it at its last message once it has not come again for `timeout` s or three of
    its own intervals, whichever is longer (a detector that stops publishing without
    ``""``). A label published once (a feed of changes) never expires.
    """

    def __init__(self) -> None:
        self.open: dict[str, float] = {}     # label -> start, in onset order
        self.level_unknown: str | None = None
        self.seen: dict[str, tuple[float, float | None]] = {}   # level label -> (last, interval)

    def feed(self, event: Event, t: float, known=None) -> list[tuple]:
        out: list[tuple] = []
        unknown = known is not None and event.label and event.label not in known
        if event.kind not in ("level", "onset", "offset"):
            raise Malformed(f"a {event.kind} event is not a level-style or onset/offset message")
        if event.kind == "level":
            keep = None if unknown else event.label
            for label in [x for x in self.open if x != keep]:
                out.append(("offset", label, self.open.pop(label), t))
                self.seen.pop(label, None)
            if unknown:
                if event.label != self.level_unknown:
                    out.append(("unknown", event.label, t))
                self.level_unknown = event.label
                return out
            self.level_unknown = None
            if event.label and event.label not in self.open:
                self.open[event.label] = t
                self.seen[event.label] = (t, None)
                out.append(("onset", event.label, t))
            elif event.label in self.seen:
                last, _ = self.seen[event.label]
                self.seen[event.label] = (max(t, last), max(0.0, t - last))
        elif unknown:
            if event.kind == "onset":
                out.append(("unknown", event.label, t))
        elif event.kind == "onset":
            if event.label not in self.open:     # a repeated onset continues the action
                self.open[event.label] = t
                out.append(("onset", event.label, t))
        else:
            if event.label not in self.open:
                raise Malformed(f"offset of {event.label} which is not going on")
            self.seen.pop(event.label, None)
            out.append(("offset", event.label, self.open.pop(event.label), t))
        return out

    def _limit(self, timeout: float, interval: float) -> float:
        return max(timeout, 3.0 * interval)

    def expire(self, t: float, timeout: float) -> list[tuple]:
        """End the refreshed level-style labels not repeated for long enough (see the class
        doc), each at its last message: ``("offset", label, start, last)`` tuples.
        `timeout` <= 0: never."""
        if timeout <= 0:
            return []
        out = []
        for label, (last, interval) in list(self.seen.items()):
            if interval is not None and t - last > self._limit(timeout, interval):
                start = self.open.pop(label)
                del self.seen[label]
                out.append(("offset", label, start, max(last, start)))
        return out

    def next_expiry(self, timeout: float) -> float | None:
        """When `expire` would end the next refreshed label if it is not repeated."""
        times = [last + self._limit(timeout, interval) for last, interval in self.seen.values()
                 if interval is not None]
        return min(times) if times and timeout > 0 else None

    def close_all(self, t: float) -> list[tuple]:
        """End everything still going on at t (the end of a recording or session)."""
        out = [("offset", label, start, max(t, start)) for label, start in self.open.items()]
        self.open.clear()
        self.seen.clear()
        self.level_unknown = None
        return out
