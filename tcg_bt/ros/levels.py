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


@dataclass(frozen=True)
class Event:
    """One parsed message. kind: "level" (label, possibly ""), "onset" or "offset"."""

    kind: str
    label: str
    confidence: float | None = None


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


def parse(data: object) -> Event:
    """Parse the `data` of one message (see the module docstring); raises `Malformed`."""
    if not isinstance(data, str):
        raise Malformed(f"expected a string, got {type(data).__name__}")
    if len(data) > MAX_MESSAGE:
        raise Malformed(f"message of {len(data)} characters (at most {MAX_MESSAGE})")
    text = data.strip()
    if not text:
        return Event("level", "")
    if text[0] == "{":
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
        unknown = set(obj) - {"label", "event", "confidence"}
        if unknown:
            raise Malformed(f"unknown JSON fields {sorted(unknown)} in {_short(text)}")
        label = _label(obj.get("label"), text)
        event = obj.get("event")
        if event not in ("onset", "offset"):
            raise Malformed(f"JSON event must be 'onset' or 'offset', got {event!r}")
        conf = obj.get("confidence")
        if conf is not None:
            if isinstance(conf, bool) or not isinstance(conf, (int, float)) \
                    or not math.isfinite(conf) or not 0.0 <= conf <= 1.0:
                raise Malformed(f"confidence must be a number in [0, 1], got {conf!r}")
            conf = float(conf)
        return Event(event, label, conf)
    if text[0] in "+-":
        return Event("onset" if text[0] == "+" else "offset", _label(text[1:].strip(), text))
    return Event("level", _label(text, text))


class LevelTracker:
    """Turns events into (label, start, end) intervals; time is whatever the caller gives.

    `feed` returns the changes the event caused: ``("onset", label, t)`` and
    ``("offset", label, start, t)`` tuples, in order. Raises `Malformed` for an
    offset of an action that is not going on.

    With `known` (a collection of labels), any other label is reported once per
    onset as ``("unknown", label, t)`` and not stored: its offsets are ignored, and
    a level-style unknown label ends what was going on (one thing at a time) and is
    remembered only as the one current level label, so its repeats are not new.
    """

    def __init__(self) -> None:
        self.open: dict[str, float] = {}     # label -> start, in onset order
        self.level_unknown: str | None = None

    def feed(self, event: Event, t: float, known=None) -> list[tuple]:
        out: list[tuple] = []
        unknown = known is not None and event.label and event.label not in known
        if event.kind == "level":
            keep = None if unknown else event.label
            for label in [x for x in self.open if x != keep]:
                out.append(("offset", label, self.open.pop(label), t))
            if unknown:
                if event.label != self.level_unknown:
                    out.append(("unknown", event.label, t))
                self.level_unknown = event.label
                return out
            self.level_unknown = None
            if event.label and event.label not in self.open:
                self.open[event.label] = t
                out.append(("onset", event.label, t))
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
            out.append(("offset", event.label, self.open.pop(event.label), t))
        return out

    def close_all(self, t: float) -> list[tuple]:
        """End everything still going on at t (the end of a recording or session)."""
        out = [("offset", label, start, max(t, start)) for label, start in self.open.items()]
        self.open.clear()
        self.level_unknown = None
        return out
