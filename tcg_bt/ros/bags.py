"""Demonstrations from rosbag2 recordings (sqlite3 or mcap), read with `rosbags` (no ROS needed).

A recording holds two level-style `std_msgs/String` topics (`tcg_bt.ros.levels`):
the robot's actions and the human's. A message's label is going on from the
message's log time until the next message that ends it (an empty string, another
label on a level-style topic, or ``-LABEL``). Labels on the human topic are the
transitions.

Each bag is one demonstration, unless `session_topic` is given: then every
message on that topic (of any type) is a boundary, the actions between two
boundaries are one demonstration, and a boundary message whose `data` is a
non-empty string names the demonstration that begins there. Actions still
going on at a boundary or at the end of the bag end there; segments with no
action are skipped. Times are seconds from the first action of the
demonstration, so a demonstration recorded from the authors' files (which
start at 0) reads back with exactly the same times.

Everything is validated; a problem raises `InputError` naming the bag, the topic
and the message time.
"""
from __future__ import annotations

from pathlib import Path
from typing import Iterable, Sequence

from ..demonstrations import Action, Demonstration, check_labels
from ..errors import InputError
from ..files import check_regular
from .levels import LevelTracker, Malformed, parse

STRING = "std_msgs/msg/String"


def _open(path: Path):
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:  # pragma: no cover - the `ros` extra is not installed
        raise InputError("reading bags needs the rosbags package: pip install 'tcg-bt[ros]'",
                         str(path)) from None
    if not path.exists():
        raise InputError("no such bag", str(path))
    if not path.is_dir():
        check_regular(path, "bag")            # an .mcap or .db3 file; never a FIFO or a device
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY))
        reader.open()
    except Exception as exc:   # rosbags raises several unrelated types for unreadable bags
        reason = " ".join(str(exc).split()) or type(exc).__name__      # one line
        raise InputError(f"cannot read bag: {reason}", str(path)) from None
    return reader


def _segment(name: str, source: str, spans: list[tuple[str, int, int, bool]]) -> Demonstration:
    origin = min(s for _, s, _, _ in spans)
    counts: dict[str, int] = {}
    actions = []
    for label, s, e, trans in sorted(spans, key=lambda x: (x[1], x[3], x[2], x[0])):
        k = counts.get(label, 0)
        counts[label] = k + 1
        actions.append(Action(label, (s - origin) / 1e9, (e - origin) / 1e9, trans, k))
    return Demonstration(name, actions, source)


def read_bag(path: str | Path, robot_topic: str, human_topic: str,
             session_topic: str | None = None) -> tuple[list[Demonstration], bool]:
    """The demonstrations of one bag, and whether it has the human topic."""
    path = Path(path)
    reader = _open(path)
    try:
        return _read(reader, path, robot_topic, human_topic, session_topic)
    finally:
        reader.close()


def _read(reader, path: Path, robot_topic: str, human_topic: str,
          session_topic: str | None) -> tuple[list[Demonstration], bool]:
    src = str(path)
    by_topic = _check_topics(reader, src, robot_topic, human_topic, session_topic)
    cut = _Segments(path, robot_topic, human_topic, session_topic)
    last = None
    for conn, t, msg in _messages(reader, src, robot_topic, human_topic, session_topic):
        last = t
        if conn.topic == session_topic:
            cut.boundary(t, getattr(msg, "data", None))
            continue
        try:
            cut.feed(conn.topic, parse(msg.data), t)
        except Malformed as exc:
            raise InputError(f"message at {t / 1e9:.9f} s: {exc}", src, field=conn.topic) from None
    if last is not None:
        cut.finish(last)
    if not cut.demos:
        raise InputError(f"no actions on {robot_topic}", src)
    return cut.demos, human_topic in by_topic


def _check_topics(reader, src: str, robot_topic: str, human_topic: str,
                  session_topic: str | None) -> dict:
    """The bag's connections by topic: the robot topic (and the session topic) must be there,
    the action topics must be `std_msgs/String`."""
    by_topic = {c.topic: c for c in reader.connections}
    topics = sorted(by_topic)
    if robot_topic not in by_topic:
        raise InputError(f"no robot topic {robot_topic!r} in the bag (topics: "
                         f"{', '.join(topics) or 'none'})", src, field="--robot-topic")
    if session_topic is not None and session_topic not in by_topic:
        raise InputError(f"no session topic {session_topic!r} in the bag (topics: "
                         f"{', '.join(topics) or 'none'})", src, field="--session-topic")
    for topic in (robot_topic, human_topic):
        for c in reader.connections:
            if c.topic == topic and c.msgtype != STRING:
                raise InputError(f"topic {topic} has type {c.msgtype}, expected {STRING}",
                                 src, field=topic)
    return by_topic


def _messages(reader, src: str, robot_topic: str, human_topic: str, session_topic: str | None):
    """(connection, log time in ns, message) of the three topics in time order, boundaries
    first at equal times (a marker and the first action of the next session may share a
    stamp); an action message must carry text."""
    wanted = [c for c in reader.connections
              if c.topic in (robot_topic, human_topic, session_topic)]
    order = {session_topic: 0, robot_topic: 1, human_topic: 2}
    try:
        messages = sorted(reader.messages(connections=wanted),
                          key=lambda m: (m[1], order[m[0].topic]))
    except Exception as exc:   # AnyReaderError and the storage plugins' own errors
        raise InputError(f"cannot read the messages: {type(exc).__name__}", src) from None
    for conn, t, raw in messages:
        try:
            msg = reader.deserialize(raw, conn.msgtype)
        except Exception as exc:   # a corrupt message: AnyReaderError, serde errors
            raise InputError(f"corrupt message at {t / 1e9:.9f} s ({type(exc).__name__})",
                             src, field=conn.topic) from None
        if conn.topic != session_topic and not isinstance(getattr(msg, "data", None), str):
            raise InputError(f"message at {t / 1e9:.9f} s has no text data", src,
                             field=conn.topic)
        yield conn, t, msg


class _Segments:
    """The demonstrations of one bag, cut at the session topic's boundaries: each action
    message's changes are kept as spans, and a boundary (or the bag's end) closes the
    actions still going on and makes the spans one demonstration."""

    def __init__(self, path: Path, robot_topic: str, human_topic: str,
                 session_topic: str | None) -> None:
        self.path, self.src = path, str(path)
        self.robot_topic, self.human_topic, self.session_topic = \
            robot_topic, human_topic, session_topic
        self.trackers = {robot_topic: LevelTracker(), human_topic: LevelTracker()}
        self.demos: list[Demonstration] = []
        self.spans: list[tuple[str, int, int, bool]] = []
        self.name: str | None = None
        self.index = 0

    def feed(self, topic: str, event, t: int) -> None:
        for ch in self.trackers[topic].feed(event, t):
            if ch[0] == "offset":
                self.spans.append((ch[1], ch[2], ch[3], topic == self.human_topic))

    def boundary(self, t: int, data) -> None:
        """A session marker at `t`: what came before is a demonstration; a non-empty text
        names the next one."""
        self.finish(t)
        self.name = data.strip() if isinstance(data, str) and data.strip() else None

    def finish(self, t: int) -> None:
        for topic, tr in self.trackers.items():
            for _, label, s, e in tr.close_all(t):
                self.spans.append((label, s, e, topic == self.human_topic))
        if self.spans:
            if not any(not x[3] for x in self.spans):
                raise InputError(f"the demonstration ending at {t / 1e9:.3f} s has human "
                                 f"actions but no robot action on {self.robot_topic}", self.src)
            stem = self.path.stem
            name = self.name or (stem if self.session_topic is None
                                 else f"{stem}_{self.index:03d}")
            self.demos.append(_segment(name, self.src, self.spans))
            self.index += 1
        self.spans = []


def read_bags(bags: Iterable[str | Path], robot_topic: str = "/robot/action",
              human_topic: str = "/human/action", transitions: Iterable[str] = (),
              session_topic: str | None = None) -> tuple[list[Demonstration], set[str]]:
    """Read bags into demonstrations; returns them and the transition labels.

    The transitions are the labels seen on `human_topic` plus the ones given;
    a given one must occur somewhere, and no robot action may carry one.
    """
    bags = list(bags)
    if not bags:
        raise InputError("no bags given", field="--bag")
    if robot_topic == human_topic:
        raise InputError(f"robot and human topics must differ, both are {robot_topic!r}",
                         field="--human-topic")
    demos: list[Demonstration] = []
    have_human = False
    for bag in bags:
        ds, h = read_bag(bag, robot_topic, human_topic, session_topic)
        demos.extend(ds)
        have_human |= h
    if not have_human:
        raise InputError(f"no bag has the human topic {human_topic!r}", field="--human-topic")
    given = set(transitions)
    seen_human = {a.label for d in demos for a in d.transitions}
    check_labels(demos, given)
    for d in demos:
        for a in d.robot_actions:
            if a.label in given or a.label in seen_human:
                raise InputError(f"{a.label} is on the robot topic {robot_topic} but is a "
                                 "transition (a human action)", d.source, field=robot_topic)
    seen = {a.label for d in demos for a in d.actions}
    for label in sorted(given - seen):
        raise InputError(f"transition label {label!r} never occurs in the bags", field="transitions")
    names: dict[str, str] = {}
    for d in demos:
        if d.name in names:
            d.name = f"{d.name}@{d.source}"
            if d.name in names:
                raise InputError(f"two demonstrations named {d.name!r}", d.source)
        names[d.name] = d.source
    return demos, given | seen_human


def write_bag(path: str | Path, demos: Sequence[Demonstration], robot_topic: str = "/robot/action",
              human_topic: str = "/human/action", session_topic: str | None = "/session",
              storage: str = "sqlite3", start: float = 1_700_000_000.0, gap: float = 5.0) -> Path:
    """Write demonstrations as a level-style recording (the inverse of `read_bags`).

    Each demonstration is placed `gap` seconds after the previous one ended; with a
    `session_topic`, a marker naming it is written at its first action. Used by the
    tests and handy for converting the authors' files into bags.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    String = store.types[STRING]
    if session_topic is None and len(demos) > 1:
        raise ValueError("several demonstrations in one bag need a session topic")
    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
    events: list[tuple[int, int, str, str]] = []   # (ns, order, topic, data)
    base = round(start * 1e9)
    for d in demos:
        t0 = d.start
        for trans in (False, True):
            xs = sorted((a for a in d.actions if a.transition == trans), key=lambda a: a.start)
            for a, b in zip(xs, xs[1:]):
                if b.start < a.end:
                    raise ValueError(f"{d.name}: {a.label} and {b.label} overlap on one topic; "
                                     "a level-style topic carries one action at a time")
        for a in d.actions:
            topic = human_topic if a.transition else robot_topic
            # offsets before onsets at equal times, so back-to-back actions stay apart
            events.append((base + round((a.start - t0) * 1e9), 2, topic, a.label))
            events.append((base + round((a.end - t0) * 1e9), 1, topic, ""))
        if session_topic is not None:
            events.append((base, 0, session_topic, d.name))
        base += round((d.end - t0 + gap) * 1e9)
    events.sort(key=lambda e: (e[0], e[1]))
    with Writer(Path(path), version=9, storage_plugin=plugin) as writer:
        conns = {topic: writer.add_connection(topic, STRING, typestore=store)
                 for topic in dict.fromkeys(
                     [robot_topic, human_topic] + ([session_topic] if session_topic else []))}
        for ns, _, topic, data in events:
            writer.write(conns[topic], ns, store.serialize_cdr(String(data=data), STRING))
    return Path(path)
