"""One way in and one way out for every file tcg-bt reads or writes, with limits.

Why a module of its own: models, demonstrations, trees and plots come from users,
other programs and other machines, so every reader must refuse the same hostile
inputs in the same way (an `InputError` naming the file, the line or field, and
what is wrong; the command line turns it into exit status 2) and every writer
must leave either the old file or the complete new one, never a torn one.

Reading (`read_bytes`, `read_text`):
- only regular files: a FIFO, a device or a socket is refused before it is
  opened for reading (opening a FIFO would block for ever);
- at most `MAX_FILE_BYTES`;
- UTF-8 text, else an error giving the byte offset and the line, never the bytes.

YAML (`load_yaml`, `compose_yaml`): libyaml's C parser when present (fast on
big files; it also caps nesting at 1,000 levels), the safe constructor's data (no
Python objects), at most `MAX_ALIASES` alias references and no recursive
alias (a 3 KB "billion laughs" file is refused at once), no duplicate keys,
integers of at most `MAX_INT_DIGITS` digits, merge keys copying at most
`MAX_MERGED` entries. `load_yaml` builds the data from the parser's events as they
come (`_EventConstructor`), never a node graph of the whole document (which took
ten times the data's memory and most of the time of reading a big model).

Numbers (`number`, `integer`): finite, within bounds, not a bool.

Writing (`atomic_write`): a unique temporary file in the target folder,
fsync of the file and of the folder, then rename. The target must be a regular
file or absent (a symlink, a folder or a device is refused), its mode is kept,
any OS error (missing or read-only folder, disk full) is an `InputError` and
leaves no temporary file behind. Several writers at once: the last complete
one wins, readers see the old file or a new complete one.

Folders (`staged_folder`): the files are written into a hidden temporary folder
beside the target, then moved into place (a folder that did not exist appears
whole, with one rename); any OS error removes the temporary folder and is an
`InputError` naming the target: nothing half-written is left behind.

One writer at a time (`exclusive_lock`): an advisory `fcntl.flock` on a hidden
lock file beside a path, for read-modify-write cycles such as `learn --update M
-o M`; a second writer waits for the first, then reads what it wrote.
"""
from __future__ import annotations

import contextlib
import errno
import math
import os
import re
import shutil
import stat
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterator

import yaml

from .errors import InputError

MAX_FILE_BYTES = 512 * 2**20        # 512 MiB: far above any model, demonstration set or tree
MAX_ALIASES = 64                     # YAML alias references per document (tcg-bt writes none)
MAX_INT_DIGITS = 15                  # integers below 10**15, exact as floats too
MAX_SECONDS = 1e12                   # |time| of a demonstration (about 31,700 years)
MAX_TOKEN = 40                       # characters of an offending token quoted in a message

_Base = getattr(yaml, "CSafeLoader", None) or yaml.SafeLoader
_MERGE = "tag:yaml.org,2002:merge"
_INT = "tag:yaml.org,2002:int"


def token(value: Any) -> str:
    """`repr` of an offending token, cut to `MAX_TOKEN` characters: messages quote the
    token that is wrong, never whole lines of someone else's file."""
    text = value if isinstance(value, str) else str(value)
    if len(text) > MAX_TOKEN:
        return repr(text[:MAX_TOKEN]) + f"... ({len(text)} characters)"
    return repr(text)


# --- reading -----------------------------------------------------------------------------------
def file_kind(mode: int) -> str:
    """What a file of this stat mode is, in words, for errors ("a folder", "a FIFO", ...)."""
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def check_regular(path: str | os.PathLike, what: str = "file") -> os.stat_result:
    """stat `path` (following symlinks); an `InputError` unless it is a readable regular file."""
    p = os.fspath(path)
    try:
        st = os.stat(p)
    except OSError as exc:
        raise InputError(f"cannot read {what}: {exc.strerror or exc}", p) from None
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"cannot read {what}: {file_kind(st.st_mode)}, expected a regular file", p)
    if st.st_size > MAX_FILE_BYTES:
        raise InputError(f"{what} is too large ({st.st_size} bytes, at most {MAX_FILE_BYTES})", p)
    return st


def read_bytes(path: str | os.PathLike, what: str = "file") -> bytes:
    """The bytes of a regular file of at most `MAX_FILE_BYTES`."""
    p = os.fspath(path)
    check_regular(p, what)
    try:
        # O_NONBLOCK: should the path have become a FIFO since the stat, open does not hang.
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise InputError(f"cannot read {what}: {exc.strerror or exc}", p) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"cannot read {what}: {file_kind(st.st_mode)}, expected a regular file", p)
        chunks, size = [], 0
        # one read for a file that does not grow; files that say size 0 (/proc) read in 64 KiB
        want = min(st.st_size, MAX_FILE_BYTES) + 1 if st.st_size else 1 << 16
        if st.st_size:
            first = os.read(fd, want)
            if len(first) < want:   # short of what was asked: the end of the file was reached
                return first
            chunks.append(first)
            size = len(first)
            if size > MAX_FILE_BYTES:
                raise InputError(f"{what} is too large (more than {MAX_FILE_BYTES} bytes)", p)
        while True:
            chunk = os.read(fd, want)
            if not chunk:
                break
            size += len(chunk)
            if size > MAX_FILE_BYTES:
                raise InputError(f"{what} is too large (more than {MAX_FILE_BYTES} bytes)", p)
            chunks.append(chunk)
        return b"".join(chunks)
    except OSError as exc:
        raise InputError(f"cannot read {what}: {exc.strerror or exc}", p) from None
    finally:
        os.close(fd)


def check_utf8(data: bytes, path: str | None) -> None:
    """`decode`'s check without its copy: an error with offset and line unless `data` is
    UTF-8 (read in pieces of 1 MiB, so a big file is not held twice)."""
    import codecs
    decoder = codecs.getincrementaldecoder("utf-8")()
    view = memoryview(data)
    step = 1 << 20
    for start in range(0, len(data), step):
        try:
            decoder.decode(view[start:start + step], start + step >= len(data))
        except UnicodeDecodeError:
            decode(data, path)          # the error, with its offset and line
            raise


def decode(data: bytes, path: str | None) -> str:
    """UTF-8 text (a leading byte-order mark is dropped); else an error with offset and line."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise InputError(f"not UTF-8 text: byte 0x{data[exc.start]:02x} at offset {exc.start}",
                         path, line) from None
    return text[1:] if text.startswith("\ufeff") else text


_OPEN_FLAGS = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
_S_ISREG = stat.S_ISREG


def read_text(path: str | os.PathLike, what: str = "file") -> str:
    """A regular UTF-8 text file, checked as `read_bytes` and `decode` say.

    The common case (a regular file that is not empty, within the limit, read whole in one
    read, UTF-8) as `read_bytes` reads it, in one frame more (`_opened_text`); anything
    else, or any OSError, goes the careful way, which gives the error (demonstration sets
    are read file by file)."""
    p = os.fspath(path)
    try:
        st = os.stat(p)
        if _S_ISREG(st.st_mode) and 0 < st.st_size <= MAX_FILE_BYTES:
            text = _opened_text(p, _OPEN_FLAGS)
            if text is not None:
                return text
    except OSError:
        pass
    return decode(read_bytes(p, what), p)


_OPEN_LISTED = _OPEN_FLAGS | getattr(os, "O_NOFOLLOW", 0)


def read_listed_text(path: str, what: str = "file") -> str:
    """`read_text` of a file that a folder listing saw as a regular file, not a link (its
    directory entry said so): the stat before opening is spared, since only a stat could
    tell a device or a FIFO from it, and the listing did. Should the path have been replaced
    since, O_NOFOLLOW refuses a link, O_NONBLOCK does not hang on a FIFO, and the fstat
    after opening sees anything else: all of these go `read_text`'s careful way."""
    text = _opened_text(path, _OPEN_LISTED)
    return read_text(path, what) if text is None else text


def _opened_text(p: str, flags: int) -> str | None:
    """The text of a regular file that is not empty, within the limit, read whole in one
    read and UTF-8, with `flags`; None for anything else (the caller goes the careful way)."""
    try:
        fd = os.open(p, flags)
        try:
            st = os.fstat(fd)
            size = st.st_size
            data = os.read(fd, size + 1) if _S_ISREG(st.st_mode) and 0 < size <= MAX_FILE_BYTES \
                else None
        finally:
            os.close(fd)
        if data is not None and len(data) <= size:      # short of what was asked: all of it
            text = data.decode("utf-8")
            return text[1:] if text.startswith("\ufeff") else text
    except (OSError, UnicodeDecodeError):
        pass
    return None


# --- numbers -----------------------------------------------------------------------------------
def number(value: Any, fld: str, lo: float = -MAX_SECONDS, hi: float = MAX_SECONDS,
           path: str | None = None, line: int | None = None, error=InputError) -> float:
    """A finite float in [lo, hi] (ints are accepted, bools are not)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(f"expected float, got {type(value).__name__}", path, line, fld)
    try:
        v = float(value)
    except OverflowError:
        raise error(f"number out of range [{lo:g}, {hi:g}]", path, line, fld) from None
    if not math.isfinite(v):
        raise error(f"must be finite, got {v}", path, line, fld)
    if v < lo:
        raise error(f"must be at least {lo:g}, got {v!r}", path, line, fld)
    if v > hi:
        raise error(f"must be at most {hi:g}, got {v!r}", path, line, fld)
    return v


def integer(value: Any, fld: str, lo: int = 0, hi: int = 10**MAX_INT_DIGITS - 1,
            path: str | None = None, line: int | None = None, error=InputError) -> int:
    """An int (not a bool) in [lo, hi]."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise error(f"expected int, got {type(value).__name__}", path, line, fld)
    if not lo <= value <= hi:
        shown = value if abs(value) < 10**MAX_INT_DIGITS else f"an integer of more than {MAX_INT_DIGITS} digits"
        raise error(f"must be at least {lo}, got {shown}" if value < lo else
                    f"must be at most {hi}, got {shown}", path, line, fld)
    return value


# --- YAML --------------------------------------------------------------------------------------
class YAMLLimitError(yaml.YAMLError):
    """A YAML document beyond a limit (aliases, duplicate keys, digits)."""

    def __init__(self, problem: str, mark=None):
        super().__init__(problem)
        self.problem = problem
        self.problem_mark = mark


class _Loader(_Base):
    """The safe loader with duplicate keys refused and integers limited in digits."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, Any] = {}
            for key_node, _ in node.value:
                if key_node.tag == _MERGE:
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.setdefault(key, key_node)
                except TypeError:
                    raise YAMLLimitError("a mapping key must be a scalar", key_node.start_mark) from None
                if first is not key_node:
                    raise YAMLLimitError(f"duplicate key {token(key)} (first on line "
                                         f"{first.start_mark.line + 1})", key_node.start_mark)
        return super().construct_mapping(node, deep=deep)

    def construct_object(self, node, deep=False):
        """The safe constructor's value; a scalar it cannot read (`!!float abc`, a date
        `2001-02-30`, `!!bool maybe`, `!!int ''`) is a YAML error at its line, where the
        safe loader raises Python's own ValueError, KeyError or IndexError."""
        try:
            return super().construct_object(node, deep=deep)
        except (ValueError, TypeError, KeyError, IndexError, AttributeError, OverflowError):
            if not isinstance(node, yaml.ScalarNode):
                raise
            kind = node.tag.rsplit(":", 1)[-1]
            raise yaml.constructor.ConstructorError(
                None, None, f"cannot read {token(node.value)} as {kind}", node.start_mark) from None

    def construct_limited_int(self, node):
        # hexadecimal digits too: 0xFFFF... is as long an integer as its digits say
        digits = sum(c in "0123456789abcdefABCDEF" for c in node.value.partition("0x")[2]
                     or node.value)
        if digits > MAX_INT_DIGITS:
            raise YAMLLimitError(f"integer of {digits} digits (at most {MAX_INT_DIGITS})",
                                 node.start_mark)
        return super().construct_yaml_int(node)


_Loader.add_constructor(_INT, _Loader.construct_limited_int)
_Loader.add_constructor("tag:yaml.org,2002:map", _Loader.construct_yaml_map)


def _check_graph(root) -> None:
    """Refuse more than `MAX_ALIASES` alias references and recursive aliases.

    A composed YAML graph shares the node of an anchor among its aliases, so a
    collection reached twice is an alias (an alias of a scalar cannot amplify and
    is not counted); iterative, so any depth is fine.
    """
    scalar = yaml.ScalarNode
    seq = yaml.SequenceNode
    if isinstance(root, scalar):
        return
    seen: set[int] = set()
    on_path: set[int] = set()
    aliases = 0
    stack: list[Any] = [root]
    while stack:
        node = stack.pop()
        if node is None:                     # the marker after a collection's children
            on_path.discard(stack.pop())
            continue
        key = id(node)
        if key in seen:
            if key in on_path:
                raise YAMLLimitError("recursive alias", node.start_mark)
            aliases += 1
            if aliases > MAX_ALIASES:
                raise YAMLLimitError(f"more than {MAX_ALIASES} alias references", node.start_mark)
            continue
        seen.add(key)
        on_path.add(key)
        stack.append(key)
        stack.append(None)
        if node.__class__ is seq or isinstance(node, seq):
            stack.extend(c for c in node.value if c.__class__ is not scalar)
        else:
            for k, v in node.value:
                if k.__class__ is not scalar:
                    stack.append(k)
                if v.__class__ is not scalar:
                    stack.append(v)


def _yaml_error(exc: yaml.YAMLError, path: str | None, prefix: str, error=InputError):
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc).split("\n", 1)[0]
    return error(f"{prefix}: {problem}", path, mark.line + 1 if mark is not None else None)


_PLAIN = "tag:tcg-bt,2025:plain"      # a plain scalar whose type is decided when it is read


class _PlainLoader(_Loader):
    """Composes without resolving plain scalars (most of a big file's time): `ScalarReader`
    resolves the ones that are read as values; labels and names are taken as written."""

    def resolve(self, kind, value, implicit):
        if kind is yaml.ScalarNode and implicit[0]:
            return _PLAIN
        return super().resolve(kind, value, implicit)


def compose_yaml(text: str, path: str | None, prefix: str = "not valid YAML", error=InputError):
    """The checked node graph of a one-document YAML text (None if empty).

    Plain scalars are left unresolved (tag `_PLAIN`): read their values with `ScalarReader`.
    """
    loader = _PlainLoader(text)
    try:
        node = loader.get_single_node()
        if node is not None:
            _check_graph(node)
        return node
    except yaml.YAMLError as exc:
        raise _yaml_error(exc, path, prefix, error) from None
    finally:
        loader.dispose()


def load_yaml(text: str | bytes, path: str | None, prefix: str = "not valid YAML", error=InputError,
              make: Callable[[tuple, dict], Any] | None = None) -> Any:
    """The Python data of a one-document YAML text, through the limits of this module.

    Constructed as the parser's events arrive (`_EventConstructor`), never through a node
    graph of the whole document: time and memory follow the data, not YAML's machinery.
    Equal strings are one object (the first `_MEMO` of them). `make(path, mapping)`: what
    each mapping becomes once read whole, given the keys and indexes from the root to it (a
    model shares equal table counts and keeps edges in slots: `tcg_bt.model.model_file`)."""
    loader = _Loader(text)
    try:
        return _EventConstructor(loader, make).document()
    except yaml.YAMLError as exc:
        raise _yaml_error(exc, path, prefix, error) from None
    except RecursionError:      # the pure-Python parser, without libyaml's nesting cap
        raise error(f"{prefix}: nested too deeply", path) from None
    finally:
        loader.dispose()


MAX_MERGED = 10_000             # mapping entries that YAML merge keys (<<) may copy, in all

_T = "tag:yaml.org,2002:"
_STR, _NULL, _BOOL, _FLOAT = _T + "str", _T + "null", _T + "bool", _T + "float"
_SEQ, _MAP, _SET, _OMAP, _PAIRS = _T + "seq", _T + "map", _T + "set", _T + "omap", _T + "pairs"
_SCALAR_TAGS = {_STR, _INT, _FLOAT, _BOOL, _NULL, _T + "binary", _T + "timestamp"}
# exactly the plain scalars that YAML 1.1 (PyYAML's resolver) reads as these numbers
_FAST_FLOAT = re.compile(r"[-+]?[0-9]+\.[0-9]*(?:[eE][-+][0-9]+)?\Z|\.[0-9]+(?:[eE][-+][0-9]+)?\Z")
_FAST_INT = re.compile(r"[-+]?(?:0|[1-9][0-9]*)\Z")
_MEMO = 1 << 15             # distinct strings made one object: the labels and field names come
                            # first and repeat; a big table's context keys are each met once
_NO_KEY = object()          # a mapping frame waiting for its next key
_MERGE_KEY = object()       # ... whose pending key is a merge key (<<)
_SEQ_FRAME, _MAP_FRAME = 1, 2


class _Frame:
    """An open collection: its data so far and what its start event said."""

    __slots__ = ("kind", "data", "anchor", "tag", "mark", "key", "key_mark", "lines", "merges",
                 "where", "kinds")

    def __init__(self, kind, data, anchor, tag, mark, where):
        self.kind, self.data, self.anchor, self.tag, self.mark = kind, data, anchor, tag, mark
        self.key = _NO_KEY
        self.key_mark = None
        self.lines: list[int] | None = [] if kind == _MAP_FRAME else None
        self.merges: dict | None = None
        self.where = where          # its key or index in the collection holding it
        self.kinds: list | None = None


class _EventConstructor:
    """The safe constructor's data (`yaml.safe_load`) built from the parser's events, with
    this module's limits: duplicate keys, keys that are not scalars, integers of more than
    `MAX_INT_DIGITS` digits, more than `MAX_ALIASES` alias references to collections, a
    recursive alias, merge keys (<<) as the safe loader reads them (copying at most
    `MAX_MERGED` entries). Iterative: any depth the parser lets through is fine. Errors are
    the YAML errors of the node at fault (its line), as the safe loader gives them."""

    def __init__(self, loader, make: Callable[[tuple, dict], Any] | None = None) -> None:
        self.loader = loader
        self.make = make
        self.strings: dict[str, str] = {}
        self.plain: dict[str, Any] = {}           # plain scalar -> its str, None or bool
        self.anchors: dict[str, tuple[Any, bool, Any]] = {}   # name -> (value, collection?, mark)
        self.open_anchors: dict[str, Any] = {}
        self.aliases = 0
        self.merged = 0

    def document(self) -> Any:
        get = self.loader.get_event
        get()                                   # StreamStartEvent
        ev = get()
        if ev.__class__ is yaml.StreamEndEvent:
            return None
        value = self._value()
        get()                                   # DocumentEndEvent
        ev = get()
        if ev.__class__ is not yaml.StreamEndEvent:
            raise yaml.composer.ComposerError("expected a single document in the stream", None,
                                              "but found another document", ev.start_mark)
        return value

    def _scalar(self, ev, key: bool) -> Any:
        tag = ev.tag
        value = ev.value
        if tag is None or tag == "!":
            if ev.implicit[0]:
                hit = self.plain.get(value, self)
                if hit is not self:
                    return hit
                if _FAST_FLOAT.match(value):
                    return float(value)
                if _FAST_INT.match(value):
                    if len(value.lstrip("+-")) > MAX_INT_DIGITS:
                        raise YAMLLimitError(f"integer of {len(value.lstrip('+-'))} digits "
                                             f"(at most {MAX_INT_DIGITS})", ev.start_mark)
                    return int(value)
                tag = self.loader.resolve(yaml.ScalarNode, value, (True, False))
                if tag == _STR:
                    if len(self.plain) < _MEMO:
                        self.plain[value] = value
                    return value
                if tag == _MERGE and key:
                    return _MERGE_KEY
                if tag in (_NULL, _BOOL):
                    out = self._construct_scalar(ev, tag)
                    self.plain[value] = out
                    return out
            else:
                return self._string(value)
        elif tag == _STR:
            return self._string(value)
        elif tag == _MERGE and key:
            return _MERGE_KEY
        return self._construct_scalar(ev, tag)

    def _string(self, value: str) -> str:
        hit = self.strings.get(value)
        if hit is not None:
            return hit
        if len(self.strings) < _MEMO:
            self.strings[value] = value
        return value

    def _construct_scalar(self, ev, tag: str) -> Any:
        node = yaml.ScalarNode(tag, ev.value, ev.start_mark, ev.end_mark, ev.style)
        try:
            return self.loader.construct_object(node)
        finally:
            self.loader.constructed_objects.pop(node, None)

    def _value(self) -> Any:
        """The value whose first event is next (a scalar, an alias or a whole collection)."""
        get = self.loader.get_event
        stack: list[_Frame] = []
        top: _Frame | None = None
        scalar_event, alias_event = yaml.ScalarEvent, yaml.AliasEvent
        seq_start, map_start = yaml.SequenceStartEvent, yaml.MappingStartEvent
        while True:
            ev = get()
            cls = ev.__class__
            wants_key = top is not None and top.kind == _MAP_FRAME and top.key is _NO_KEY
            if cls is scalar_event:
                value = self._scalar(ev, wants_key)
                if ev.anchor is not None:
                    self._anchor(ev.anchor, value, False, ev.start_mark)
                mark = ev.start_mark
                collection = False
            elif cls is alias_event:
                value, collection, mark = self._alias(ev)
                if value is _MERGE_KEY and not wants_key:       # an anchored merge key
                    raise yaml.constructor.ConstructorError(
                        None, None, f"could not determine a constructor for the tag {_MERGE!r}", mark)
            elif cls is seq_start or cls is map_start:
                if ev.anchor is not None:
                    self._check_anchor(ev.anchor, ev.start_mark)
                    self.open_anchors[ev.anchor] = ev.start_mark
                kind = _SEQ_FRAME if cls is seq_start else _MAP_FRAME
                tag = ev.tag if ev.tag not in (None, "!") else None
                if tag is not None:
                    _check_collection_tag(tag, kind, ev.start_mark)
                if top is None:
                    where = None
                elif top.kind == _SEQ_FRAME:
                    where = len(top.data)
                else:
                    where = top.key
                frame = _Frame(kind, [] if kind == _SEQ_FRAME else {}, ev.anchor, tag,
                               ev.start_mark, where)
                if tag in (_OMAP, _PAIRS):
                    frame.kinds = []
                if top is not None:
                    stack.append(top)
                top = frame
                continue
            else:                               # the end of the open collection
                frame = top
                value = self._finish(frame, stack)
                mark = frame.mark
                collection = True
                if frame.anchor is not None:
                    del self.open_anchors[frame.anchor]
                    self.anchors[frame.anchor] = (value, True, frame.mark)
                top = stack.pop() if stack else None
                wants_key = top is not None and top.kind == _MAP_FRAME and top.key is _NO_KEY
            if top is None:
                return value
            if top.kind == _SEQ_FRAME:
                top.data.append(value)
                if top.kinds is not None:
                    top.kinds.append((value if collection else None, mark))
            elif wants_key:
                if value is _MERGE_KEY:
                    top.key = _MERGE_KEY
                    top.key_mark = ev.value if cls is scalar_event else "<<"
                    continue
                try:
                    present = value in top.data
                except TypeError:
                    raise YAMLLimitError("a mapping key must be a scalar", mark) from None
                if present:
                    first = list(top.data).index(value)
                    raise YAMLLimitError(f"duplicate key {token(value)} (first on line "
                                         f"{top.lines[first] + 1})", mark)
                top.key = value
                top.key_mark = mark
            elif top.key is _MERGE_KEY:
                if top.merges is None:
                    top.merges = {}
                top.merges.pop(top.key_mark, None)   # the last merge key of one name wins
                top.merges[top.key_mark] = (value, collection, mark)
                top.key = _NO_KEY
            else:
                top.data[top.key] = value
                top.lines.append(top.key_mark.line)
                top.key = _NO_KEY

    def _check_anchor(self, name: str, mark) -> None:
        first = self.anchors.get(name)
        first_mark = first[2] if first is not None else self.open_anchors.get(name)
        if first_mark is not None:
            raise yaml.composer.ComposerError("found duplicate anchor; first occurrence", first_mark,
                                              "second occurrence", mark)

    def _anchor(self, name: str, value: Any, collection: bool, mark) -> None:
        self._check_anchor(name, mark)
        self.anchors[name] = (value, collection, mark)

    def _alias(self, ev) -> tuple[Any, bool, Any]:
        if ev.anchor in self.open_anchors:
            raise YAMLLimitError("recursive alias", ev.start_mark)
        hit = self.anchors.get(ev.anchor)
        if hit is None:
            raise yaml.composer.ComposerError(None, None, "found undefined alias", ev.start_mark)
        value, collection, anchor_mark = hit
        if value is _MERGE_KEY:         # an error where the safe loader gives it: at the anchor
            return value, False, anchor_mark
        if collection:
            self.aliases += 1
            if self.aliases > MAX_ALIASES:
                raise YAMLLimitError(f"more than {MAX_ALIASES} alias references", ev.start_mark)
        return value, collection, ev.start_mark

    def _finish(self, frame: _Frame, stack: list[_Frame]) -> Any:
        """The Python value of a collection whose end event came."""
        data = frame.data
        if frame.kind == _SEQ_FRAME:
            if frame.kinds is not None:             # !!omap, !!pairs: [(key, value), ...]
                what = "an ordered map" if frame.tag == _OMAP else "pairs"
                out = []
                for (item, mark) in frame.kinds:
                    if not isinstance(item, dict):
                        raise yaml.constructor.ConstructorError(
                            f"while constructing {what}", frame.mark,
                            f"expected a mapping of length 1, but found "
                            f"{'sequence' if isinstance(item, list) else 'scalar'}", mark)
                    if len(item) != 1:
                        raise yaml.constructor.ConstructorError(
                            f"while constructing {what}", frame.mark,
                            f"expected a single mapping item, but found {len(item)} items", mark)
                    out.append(next(iter(item.items())))
                return out
            return data
        if frame.key is not _NO_KEY:                # cannot happen: the parser pairs them
            raise YAMLLimitError("a mapping key without a value", frame.mark)
        if frame.merges:
            data = self._merged(frame)
        if frame.tag == _SET:
            return set(data)
        if self.make is not None:
            return self.make(tuple(f.where for f in stack[1:]) + ((frame.where,) if stack else ()),
                             data)
        return data

    def _merged(self, frame: _Frame) -> dict:
        """The mapping with its merge keys' mappings under its own entries, as the safe loader
        merges them: the own entries win, then the first of a list of mappings (PyYAML 6)."""
        sources: list[dict] = []
        for value, collection, mark in frame.merges.values():
            items = value if isinstance(value, list) and collection else [value]
            for item in reversed(items):
                if isinstance(item, set):
                    item = dict.fromkeys(item)
                if not isinstance(item, dict):
                    found = "sequence" if isinstance(item, list) else "scalar"
                    raise yaml.constructor.ConstructorError(
                        "while constructing a mapping", frame.mark,
                        f"expected a mapping {'' if items is value else 'or list of mappings '}"
                        f"for merging, but found {found}", mark)
                sources.append(item)
        out: dict = {}
        for item in sources:
            self.merged += len(item)
            if self.merged > MAX_MERGED:
                raise YAMLLimitError(f"merge keys copy more than {MAX_MERGED} entries", frame.mark)
            out.update(item)                        # a later source wins, as the safe loader's
        out.update(frame.data)
        return out


def _check_collection_tag(tag: str, kind: int, mark) -> None:
    """The safe loader's error for a collection of a tag it cannot build."""
    found = "sequence" if kind == _SEQ_FRAME else "mapping"
    problem = None
    if tag in _SCALAR_TAGS:
        problem = f"expected a scalar node, but found {found}"
    elif tag in (_MAP, _SET):
        if kind == _SEQ_FRAME:
            problem = "expected a mapping node, but found sequence"
    elif tag == _SEQ:
        if kind == _MAP_FRAME:
            problem = "expected a sequence node, but found mapping"
    elif tag in (_OMAP, _PAIRS):
        if kind == _MAP_FRAME:
            problem = "expected a sequence, but found mapping"
    else:
        problem = f"could not determine a constructor for the tag {tag!r}"
    if problem is not None:
        raise yaml.constructor.ConstructorError(None, None, problem, mark)


_DECIMAL = re.compile(r"[-+]?(?:[0-9]+\.[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?\Z")


class ScalarReader:
    """Python values of scalar nodes (`'.nan'` is NaN, `'3'` is 3) with the integer limit.

    A plain decimal such as `2.874` is read directly (the common case of times); any
    other scalar goes through YAML's resolver and the safe constructor.
    """

    def __init__(self) -> None:
        self._loader = _Loader("")

    def __call__(self, node):
        if not isinstance(node, yaml.ScalarNode):
            return node
        if node.tag == _PLAIN:
            if _DECIMAL.match(node.value):
                return float(node.value)
            tag = yaml.resolver.Resolver.resolve(self._loader, yaml.ScalarNode, node.value, (True, False))
            node = yaml.ScalarNode(tag, node.value, node.start_mark, node.end_mark, node.style)
        value = self._loader.construct_object(node)
        self._loader.constructed_objects.clear()
        return value


# --- writing -----------------------------------------------------------------------------------
def _fsync_dir(folder: str) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return                      # a platform or file system without folder fsync
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write(path: str | os.PathLike, data: str | bytes, what: str = "file") -> None:
    """Write `data` to `path` so that the path holds the old or the complete new content.

    See the module docstring; any failure is an `InputError` naming `path`.
    """
    p = os.fspath(path)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    folder = os.path.dirname(os.path.abspath(p))
    mode = None
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise InputError(f"cannot write {what}: {exc.strerror or exc}", p) from None
    if st is not None:
        if stat.S_ISLNK(st.st_mode):
            raise InputError(f"cannot write {what}: it is a symbolic link; refusing to replace it", p)
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"cannot write {what}: it is {file_kind(st.st_mode)}; refusing to replace it", p)
        mode = stat.S_IMODE(st.st_mode)
    if not os.path.isdir(folder):
        raise InputError(f"cannot write {what}: folder {token(os.path.dirname(p) or '.')} does not exist", p)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(p)}.", suffix=".tmp", dir=folder)
        try:
            view = memoryview(payload)
            while view:
                n = os.write(fd, view)
                view = view[n:]
            if mode is None:            # a new file: the mode open() would give it (umask)
                umask = os.umask(0)
                os.umask(umask)
                mode = 0o666 & ~umask
            os.fchmod(fd, mode)
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, p)
        tmp = None
        _fsync_dir(folder)
    except OSError as exc:
        reason = "disk full" if exc.errno == errno.ENOSPC else (exc.strerror or str(exc))
        raise InputError(f"cannot write {what}: {reason}", p) from None
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass


def _os_reason(exc: OSError) -> str:
    return "disk full" if exc.errno == errno.ENOSPC else (exc.strerror or str(exc))


def check_folder_target(path: str | os.PathLike, what: str = "folder", fld: str | None = None) -> None:
    """An `InputError` unless `path` is an existing folder or could be made one: not empty,
    not a file, not under a file, a name the file system takes."""
    p = os.fspath(path)
    if not p:
        raise InputError(f"cannot write {what}: an empty folder name", field=fld)
    _anchor(p, what)


def _anchor(p: str, what: str) -> tuple[str, list[str]]:
    """The nearest existing folder at or above `p`, and the names below it to be made."""
    missing: list[str] = []
    here = os.path.abspath(p)
    while True:
        try:
            st = os.stat(here)
        except (FileNotFoundError, NotADirectoryError):      # missing, or under a file
            parent, name = os.path.split(here)
            if not name or parent == here:
                raise InputError(f"cannot write {what}: no folder to write into", p) from None
            missing.append(name)
            here = parent
            continue
        except OSError as exc:          # a name too long, a loop of links, no permission
            raise InputError(f"cannot write {what}: {_os_reason(exc)}", p) from None
        if not stat.S_ISDIR(st.st_mode):
            kind = "a file" if stat.S_ISREG(st.st_mode) else file_kind(st.st_mode)
            if not missing:
                raise InputError(f"cannot write {what}: it is {kind}, expected a folder", p)
            raise InputError(f"cannot write {what}: {here} is {kind}, not a folder", p)
        return here, missing[::-1]


@contextlib.contextmanager
def staged_folder(path: str | os.PathLike, what: str = "folder", fld: str | None = None
                  ) -> Iterator[str]:
    """Yield a temporary folder to write the content of folder `path` into; on success its
    files are moved into `path` (made if need be), on any failure it is removed. An OS
    error on the way is an `InputError` naming `path` and the reason."""
    p = os.fspath(path)
    check_folder_target(p, what, fld)
    anchor, missing = _anchor(p, what)
    try:
        tmp = tempfile.mkdtemp(prefix=".tcg-bt-", suffix=".tmp", dir=anchor)
    except OSError as exc:
        raise InputError(f"cannot write {what}: {_os_reason(exc)}", p) from None
    try:
        staging = os.path.join(tmp, *missing)
        os.makedirs(staging, exist_ok=True)
        yield staging
        if missing:
            top = os.path.join(anchor, missing[0])
            if not os.path.lexists(top):
                os.rename(os.path.join(tmp, missing[0]), top)      # the new folder, whole
            else:                                                   # made meanwhile: merge
                _merge(os.path.join(tmp, missing[0]), top)
        else:
            _merge(tmp, anchor)
    except OSError as exc:
        raise InputError(f"cannot write {what}: {_os_reason(exc)}", p) from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _merge(src: str, dst: str) -> None:
    """Move the entries of folder `src` into folder `dst` (files replace files of their name)."""
    for entry in sorted(os.listdir(src)):
        a, b = os.path.join(src, entry), os.path.join(dst, entry)
        if os.path.isdir(a) and not os.path.islink(a):
            if os.path.lexists(b):
                if not os.path.isdir(b):
                    raise OSError(errno.EEXIST, f"{b} exists and is not a folder")
                _merge(a, b)
            else:
                os.rename(a, b)
        else:
            if os.path.isdir(b):
                raise OSError(errno.EISDIR, f"{b} is a folder")
            os.replace(a, b)


@contextlib.contextmanager
def exclusive_lock(path: str | os.PathLike, what: str = "file",
                   waiting: Callable[[str], None] | None = None) -> Iterator[None]:
    """Hold an exclusive advisory lock for `path` (`fcntl.flock` on the hidden file
    `.NAME.lock` beside it) while the body runs: another holder waits until it is released.
    `waiting(message)` is called once when the lock is held by someone else. The lock file
    is removed on release; a waiter that then holds a removed file's lock tries again, so
    two holders never overlap. An OS error is an `InputError` naming `path`."""
    import fcntl
    p = os.fspath(path)
    folder, name = os.path.split(os.path.abspath(p))
    lock = os.path.join(folder, f".{name}.lock")
    told = False
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o644)
        except OSError as exc:
            raise InputError(f"cannot lock {what}: {_os_reason(exc)}", p) from None
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                if waiting is not None and not told:
                    waiting(f"{p}: waiting for another writer of this {what} to finish")
                    told = True
                fcntl.flock(fd, fcntl.LOCK_EX)
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(lock))
            except FileNotFoundError:
                same = False
        except OSError as exc:
            os.close(fd)
            raise InputError(f"cannot lock {what}: {_os_reason(exc)}", p) from None
        if same:
            break
        os.close(fd)            # the holder before removed this lock file: take the new one
    try:
        yield
    finally:
        try:
            os.unlink(lock)
        except OSError:
            pass
        os.close(fd)
