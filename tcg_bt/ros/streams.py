"""Perception streams: parsed messages (`tcg_bt.ros.levels`) to `tcg_bt.Observation`, per source.

The node (`tcg_bt.ros.node`) keeps one `Streams` per session. It needs no rclpy, so the
rules below are tested without ROS:

- **Sources.** Every message belongs to a source: its JSON ``source`` field, else the
  topic's (``~/observation`` is ``observation``, the second topic ``observation2``).
  Each source has its own level-style state, so a vision detector's ``""`` at 30 Hz ends
  only vision's detections, never a speech response posted on the same topic. At most
  `MAX_SOURCES` sources: a message naming one more is malformed.
- **Identity.** Every observation gets an id of its own (``SOURCE#N``, `Observation.id`):
  an onset and its offset share it, two responses of one label never do, so a repeated
  label is a second response and an offset closes only its own onset. JSON onsets and
  offsets carrying an ``id`` are tracks: an offset closes the onset of the same label
  and id (tracks of one label may overlap; at most `MAX_TRACKS` open per source).
- **Complete responses** (one message per response, after it ended) are posted once,
  with their end: their own timing when the message gives it (``start``/``end`` in ROS
  seconds, or ``duration``/``age`` before arrival; an end after arrival is taken as
  arrival), else *judged*: ending at arrival and lasting `judge(label)` (the node: the
  label's median duration in the model's perception statistics, which is never below
  its gate, else the ``oneshot_duration`` parameter). A judged response begins no
  earlier than the previous complete response of its label and source ended, and no
  earlier than the session began. A complete response that ended before the session
  began is reported as ``("early", label)``.
- **Refreshed level labels** end at their last message when the feed stops repeating
  them (`LevelTracker.expire`, the ``level_timeout`` parameter).
"""
from __future__ import annotations

import itertools
import math
from typing import Callable, Iterable

from ..observation import Observation
from .levels import Event, LevelTracker, Malformed

MAX_SOURCES = 16
MAX_TRACKS = 256


class _Stream:
    def __init__(self) -> None:
        self.tracker = LevelTracker()
        self.ids: dict[str, tuple[str, float | None]] = {}          # open label -> (id, conf)
        self.tracks: dict[tuple[str, object], tuple[float, str, float | None]] = {}
        self.last_end: dict[str, float] = {}                        # complete responses


class Streams:
    """The stream state of one session (see the module doc). `feed` and `expire` return
    what to do: `Observation` objects to post, and ``("unknown", label)`` /
    ``("early", label)`` tuples to count; `feed` raises `Malformed` (nothing else)."""

    def __init__(self, known: Iterable[str], judge: Callable[[str], float],
                 level_timeout: float = 0.5, session_start: float = -math.inf) -> None:
        self.known = frozenset(known)
        self.judge = judge
        self.level_timeout = level_timeout
        self.session_start = session_start
        self.streams: dict[str, _Stream] = {}
        self._n = itertools.count(1)
        self.judged: list[tuple[str, float, float]] = []   # (label, start, end) of judged ones

    def _stream(self, source: str) -> _Stream:
        s = self.streams.get(source)
        if s is None:
            if len(self.streams) >= MAX_SOURCES:
                raise Malformed(f"source {source!r}: more than {MAX_SOURCES} sources")
            s = self.streams[source] = _Stream()
        return s

    def _id(self, source: str) -> str:
        return f"{source}#{next(self._n)}"

    def feed(self, event: Event, t: float, source: str = "observation") -> list:
        source = event.source or source
        if event.kind == "empty":
            return []
        label = event.label
        unknown = bool(label) and label not in self.known
        if event.kind == "complete":
            if unknown:
                return [("unknown", label)]
            return self._complete(self._stream(source), source, event, t)
        s = self._stream(source)
        if event.ident is not None and event.kind in ("onset", "offset"):
            return self._track(s, source, event, t, unknown)
        out: list = []
        for ch in s.tracker.feed(event, t, known=self.known):
            if ch[0] == "unknown":
                out.append(("unknown", ch[1]))
            elif ch[0] == "onset":
                ident = self._id(source)
                s.ids[ch[1]] = (ident, event.confidence)
                out.append(Observation(ch[1], ch[2], None, event.confidence, ident))
            else:
                out.append(self._offset(s, source, ch, event.confidence))
        return out

    def _offset(self, s: _Stream, source: str, ch: tuple, conf: float | None) -> Observation:
        ident, conf0 = s.ids.pop(ch[1], (None, None))
        return Observation(ch[1], ch[2], ch[3], conf0 if conf is None else conf,
                           ident or self._id(source))

    def _track(self, s: _Stream, source: str, event: Event, t: float, unknown: bool) -> list:
        key = (event.label, event.ident)
        if unknown:
            return [("unknown", event.label)] if event.kind == "onset" else []
        if event.kind == "onset":
            if key in s.tracks:
                return []                    # a repeated onset continues the track
            if len(s.tracks) >= MAX_TRACKS:
                raise Malformed(f"more than {MAX_TRACKS} open tracks on source {source!r}")
            ident = self._id(source)
            s.tracks[key] = (t, ident, event.confidence)
            return [Observation(event.label, t, None, event.confidence, ident)]
        if key not in s.tracks:
            raise Malformed(f"offset of {event.label} id {event.ident!r} which is not going on")
        start, ident, conf = s.tracks.pop(key)
        return [Observation(event.label, start, max(t, start),
                            conf if event.confidence is None else event.confidence, ident)]

    def _complete(self, s: _Stream, source: str, event: Event, t: float) -> list:
        label = event.label
        if event.start is not None:
            end = min(event.end, t)
            start = min(event.start, end)
        elif event.duration is not None:
            end = t - (event.age or 0.0)
            start = end - event.duration
        else:
            end = t
            start = max(t - self.judge(label), s.last_end.get(label, -math.inf))
            self.judged.append((label, start, end))
        if end < self.session_start:
            return [("early", label)]
        start = max(start, self.session_start)
        s.last_end[label] = max(end, s.last_end.get(label, -math.inf))
        return [Observation(label, start, end, event.confidence, self._id(source))]

    def expire(self, t: float) -> list[Observation]:
        out = []
        for source, s in self.streams.items():
            for ch in s.tracker.expire(t, self.level_timeout):
                out.append(self._offset(s, source, ch, None))
        return out

    def next_expiry(self) -> float | None:
        times = [x for x in (s.tracker.next_expiry(self.level_timeout)
                             for s in self.streams.values()) if x is not None]
        return min(times) if times else None
