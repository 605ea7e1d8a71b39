"""Reading files and folders of demonstrations: as a list, or one at a time as a stream.

Folders are walked for their files ending in `.txt` (text), `.yaml` or `.yml` (YAML):
others are skipped (`Listing.skipped`), hidden ones too; a file given directly is read
whatever its name (YAML by those two extensions, else text). A file met twice (the same
folder twice, a file and its folder, a link to a file already listed) is read once.
"""
from __future__ import annotations

import gc
import itertools
import operator
import os
import stat
from collections import Counter
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

from ..errors import InputError
from ..files import read_listed_text, read_text
from ..limits import token
from .demonstration import Action, Demonstration, check_label, check_labels
from .text_format import (Plan, Planned, build_planned, parse_text, parse_text_careful, plan_text,
                          stems_of)
from .yaml_format import parse_yaml

_new_tuple = tuple.__new__


DEMO_SUFFIXES = (".txt", ".yaml", ".yml")    # what a folder's walk reads (YAML: the last two)


class Listing:
    """What listing the given paths found besides the files to read: `skipped`, the files of
    folders whose names do not end in one of `DEMO_SUFFIXES` (never read), and `duplicates`,
    (path, first) for a file met again (the same folder twice, a file given directly and
    through its folder, a symbolic or hard link to a file already listed): read once, as
    `first`."""

    __slots__ = ("skipped", "duplicates")

    def __init__(self) -> None:
        self.skipped: list[str] = []
        self.duplicates: list[tuple[str, str]] = []

    def messages(self) -> list[str]:
        """One warning per file met again."""
        return [f"{path}: given twice: read once" if path == first else
                f"{path}: the same file as {first}: read once" for path, first in self.duplicates]


class ListingWarning(UserWarning):
    """A file given twice (warned when no `Listing` is passed to collect it)."""


def _walk(top: str, dev: int, skipped: list[str]) -> tuple[dict[str, bool], dict[str, Any]]:
    """Every file under `top` whose name ends in one of `DEMO_SUFFIXES`, except hidden ones,
    each with whether its directory entry says a regular file (not a link:
    `read_listed_text` then spares a stat); and each one's identity (device, inode) where
    known, for `list_files` to read a file met twice once. The identity of a regular file is
    its folder's device (one stat per folder) and its entry's inode (from the listing: no
    stat per file); a link's is its target's (a stat, links are few). Other files go to
    `skipped`. An unreadable folder, a symbolic link to a folder (not followed: it could
    loop) or a special file is an error, never skipped (special files when read)."""
    def fail(exc: OSError) -> None:
        raise InputError(f"cannot read folder: {exc.strerror or exc}", exc.filename or top)

    out: dict[str, bool] = {}
    keys: dict[str, Any] = {}
    suffixes = DEMO_SUFFIXES
    pending = [(top, dev)]
    while pending:
        root, dev = pending.pop()
        try:
            with os.scandir(root) as it:
                entries = list(it)
        except OSError as exc:
            fail(exc)
        for entry in entries:
            name = entry.name
            if name.startswith("."):
                continue
            try:
                folder = entry.is_dir()
            except OSError:
                folder = False
            if not folder:
                if not name.endswith(suffixes):
                    skipped.append(entry.path)
                    continue
                try:
                    regular = entry.is_file(follow_symlinks=False)
                except OSError:
                    regular = False
                out[entry.path] = regular
                if regular:
                    keys[entry.path] = (dev, entry.inode())
                else:                   # a link (or a special file, refused when read)
                    try:
                        st = os.stat(entry.path)
                        keys[entry.path] = (st.st_dev, st.st_ino)
                    except OSError:
                        pass            # dangling: read_text says so
            elif entry.is_symlink():
                raise InputError("a symbolic link to a folder inside a demonstration folder: "
                                 "give the folder itself", entry.path)
            else:
                try:
                    sub = entry.stat(follow_symlinks=False).st_dev    # a mount point's differs
                except OSError as exc:
                    fail(exc)
                pending.append((entry.path, sub))
    return out, keys


def list_files(paths: Iterable[str | os.PathLike], notes: Listing | None = None
               ) -> tuple[list[str], list[bool]]:
    """The files of `paths` (a folder: its files named as `DEMO_SUFFIXES` say, sorted), each
    with whether the folder's listing saw a regular file (a path given itself: False, it is
    checked when read); a file met again is left out (`Listing.duplicates`, warned as a
    `ListingWarning` without `notes`). One stat per path given and per folder, none per
    file of a folder."""
    out: list[str] = []
    regular: list[bool] = []
    seen: dict[Any, str] = {}
    report = notes if notes is not None else Listing()
    dups = report.duplicates
    for p in paths:
        p = os.fspath(p)
        try:
            st = os.stat(p)
        except (OSError, ValueError):
            st = None
        if st is not None and stat.S_ISDIR(st.st_mode):
            before = len(report.skipped)
            found, keys = _walk(p, st.st_dev, report.skipped)
            if not found:
                skipped = report.skipped[before:]
                raise InputError("folder holds no demonstration files (names ending in "
                                 f"{', '.join(DEMO_SUFFIXES)})"
                                 + (f"; {len(skipped)} other file(s) skipped, such as "
                                    f"{token(os.path.basename(skipped[0]))}" if skipped else ""),
                                 str(p))
            get = keys.get
            for name in sorted(found):
                key = get(name)
                if key is not None:
                    first = seen.get(key)
                    if first is not None:
                        dups.append((name, first))
                        continue
                    seen[key] = name
                out.append(name)
                regular.append(found[name])
        elif st is not None or os.path.lexists(p):
            if st is not None:
                first = seen.get((st.st_dev, st.st_ino))
                if first is not None:
                    dups.append((p, first))
                    continue
                seen[(st.st_dev, st.st_ino)] = p
            out.append(p)           # not a folder: read_text says if it is not a regular file
            regular.append(False)
        else:
            raise InputError("no such file or folder", p)
    if notes is None and dups:
        import warnings
        for msg in report.messages():
            warnings.warn(msg, ListingWarning, stacklevel=3)
    return out, regular


def read_demonstrations(paths: Iterable[str | os.PathLike], transitions: Iterable[str] = (),
                        notes: Listing | None = None) -> tuple[list[Demonstration], set[str]]:
    """Read files and folders of demonstrations (text or YAML by extension; in a folder only
    the files named as `DEMO_SUFFIXES` say, each file once: see `list_files`; `notes`
    collects what was skipped and met twice).

    Returns the demonstrations and the set of transition labels (given plus
    declared in YAML files).
    """
    given = set(transitions)
    trans = set(given)
    demos: list[Demonstration] = []
    text_files = []                     # (path, the listing saw a regular file)
    for f, listed in zip(*list_files(paths, notes)):
        if f.endswith((".yaml", ".yml")):
            ds, t = parse_yaml(_read(f, listed), f, given)
            trans |= t
            demos.extend(ds)
        else:
            text_files.append((f, listed))
    # Text files learn their transitions from the command line and YAML files.
    demos.extend(_parse_many(text_files, trans))
    if not demos:
        raise InputError("no demonstrations given")
    demos = [_mark(d, trans) for d in demos]
    # A declared transition that does not occur is allowed (a handful of demonstrations in
    # which nobody answered incorrectly; a single held-out file): `checks` warns at learning.
    check_labels(demos, trans)
    for d in demos:
        if not d.robot_actions:
            raise InputError("demonstration has no non-transition (robot) action; "
                             f"transitions are {sorted(trans)}", d.source)
    names: dict[str, str] = {}
    for d in demos:
        if d.name in names and names[d.name] != d.source:
            d.name = f"{d.name}@{d.source}"
        names[d.name] = d.source
    return demos, trans


def _read(f: Path | str, listed: bool = False) -> str:
    """A regular UTF-8 file (`tcg_bt.files.read_text`): a FIFO, a device, an unreadable
    file or bytes that are not UTF-8 are errors naming the file. `listed`: a folder's
    listing saw a regular file there (`tcg_bt.files.read_listed_text` spares a stat)."""
    return read_listed_text(f, "file") if listed else read_text(f, "file")


def _parse_many(files: list[tuple[str, bool]], trans: set[str]) -> list[Demonstration]:
    # Serial on purpose: measured, a process pool loses more to pickling than it gains.
    # The cyclic garbage collector is paused meanwhile: these objects hold no cycles, and
    # its full passes over millions of young actions made reading grow faster than linearly.
    enabled = gc.isenabled()
    gc.disable()
    try:
        return [parse_text(_read(p, listed), p, trans) for p, listed in files]
    finally:
        if enabled:
            gc.enable()


def _mark(demo: Demonstration, transitions: set[str]) -> Demonstration:
    if all(a.transition == (a.label in transitions) for a in demo.actions):
        return demo
    actions = [Action(a.label, a.start, a.end, a.label in transitions, a.index) for a in demo.actions]
    return Demonstration(demo.name, actions, demo.source)


class DemonstrationStream:
    """Demonstrations read one at a time, so that memory need not hold the whole set.

    `iter_demonstrations(paths, transitions)` makes one. Building it lists the files and
    reads the YAML files, which may declare transitions for every file: so
    `stream.transitions` is the complete set (what `read_demonstrations` returns second)
    before the first text file is read. Iterating then yields each demonstration exactly
    as `read_demonstrations` would list it (same order, same transition marks, same
    renaming of clashing names), and it raises the same `InputError`s in the same order:
    a file's error when that file is reached, the checks on the whole set (a reserved or
    empty label, a demonstration left without robot actions by another file's
    transitions) after the last file, before the iteration ends, so a consumer that runs to the end never learns from a set
    `read_demonstrations` would refuse. A stream can be iterated more than once
    (each pass reads the files again); labels are interned, one string per label.
    With several YAML files their demonstrations are parsed twice (once for the
    transitions they declare), with one they are kept from the first parse.
    `stream.listing` (a `Listing`) says which files of the folders were skipped and
    which were met twice (read once).
    """

    def __init__(self, paths: Iterable[str | os.PathLike], transitions: Iterable[str] = ()):
        self._given = set(transitions)
        paths = list(paths)
        self.listing = Listing()        # files of the folders skipped, files met twice
        files, regular = list_files(paths, self.listing)
        self._text = [f for f in files if not f.endswith((".yaml", ".yml"))]
        # per text file: the listing saw a regular file (`read_listed_text` spares a stat)
        self._regular = regular if len(self._text) == len(files) else \
            [r for f, r in zip(files, regular) if not f.endswith((".yaml", ".yml"))]
        self._yaml = [f for f in files if f.endswith((".yaml", ".yml"))] \
            if len(self._text) < len(files) else []
        self._kept: list[Demonstration] | None = None
        trans = set(self._given)
        watch: set[str] = set()         # the names that may clash: only these are remembered
        for f in self._yaml:
            ds, t = parse_yaml(_read(f), f, self._given)
            trans |= t
            watch.update(d.name for d in ds)
            if len(self._yaml) == 1:
                self._kept = ds
        if not files:
            raise InputError("no demonstrations given")
        self._stems = stems_of(self._text)
        if len(set(self._stems)) < len(self._stems):      # stems of several files
            watch.update(stem for stem, n in Counter(self._stems).items() if n > 1)
        if "@" in "".join(self._stems):                     # a renamed name has an '@'
            watch.update(stem for stem in self._stems if "@" in stem)
        try:
            check_labels([], trans)
        except InputError:
            # learning refuses a reserved transition label before it reads a demonstration;
            # the list reader names the first file that uses it: on this fatal path, ask it
            read_demonstrations(paths, self._given, Listing())
            raise
        self._watch = watch
        self.transitions: set[str] = trans
        self.files = len(files)
        self.demonstrations = 0         # how many the latest pass yielded

    def _yaml_items(self) -> Iterator[tuple[Demonstration, bool]]:
        """The YAML files' demonstrations, each with False (not from a text file: its marks
        are checked against every transition label known)."""
        for d in self._kept if self._kept is not None else (
                d for f in self._yaml for d in parse_yaml(_read(f), f, self._given)[0]):
            yield d, False

    def _text_items(self, raw: bool = False, sink: Callable[..., bool] | None = None,
                    direct: dict | None = None, known: set | None = None
                    ) -> Iterator[tuple[Any, "Plan | None"]]:
        """(The hook a subclass overrides to parse the text files elsewhere: `parallel`.)
        The text files' demonstrations in order, each with its plan or None (with `raw`,
        `Planned` items where a plan is given). With a `sink`, a planned file whose plan is
        in `direct` (checked, nothing refused) goes to `sink(plan, flags, starts, ends, path)`
        at once and is counted as yielded, unless the sink returns False. A new plan with a
        robot action whose (label, transition) pairs are all in `known` (the pairs checked,
        while nothing was refused) goes into `direct` here, as `_pass` would put it."""
        trans = self.transitions
        flags_of: dict[Plan, tuple[bool, ...]] = {}
        sinking = raw and sink is not None
        lt = operator.lt
        for p, stem, listed in zip(self._text, self._stems, self._regular):
            # `_read(p, listed)` written out: one frame fewer per file
            text = read_listed_text(p, "file") if listed else read_text(p, "file")
            found = plan_text(text)
            if found is None:
                yield parse_text_careful(text, p, trans, stem), None
                continue
            plan, starts, ends = found
            found = None
            taken = flags = direct.get(plan) if sinking else None   # a plan in `direct` has a
            if flags is None:                                       # robot action
                flags = flags_of.get(plan)
                if flags is None:
                    flags = flags_of[plan] = tuple(map(trans.__contains__, plan.labels))
                if False not in flags:
                    yield parse_text_careful(text, p, trans, stem), None   # it says what is wrong
                    continue
                if sinking and known and known.issuperset(zip(plan.labels, flags)):
                    taken = direct[plan] = flags
            text = None         # not held while the file is counted (a long one's is big)
            if taken is not None and all(map(lt, starts, starts[1:])) \
                    and sink(plan, taken, starts, ends, p):
                self.demonstrations += 1
                continue
            if raw and all(map(lt, starts, starts[1:])):
                yield _new_tuple(Planned, (plan, flags, starts, ends, p)), plan
            else:
                yield build_planned(plan, starts, ends, flags, p, stem)

    def _text_demos(self) -> Iterator[Demonstration]:
        """The text files, in order (`parallel` parses them on several processes)."""
        for d, _ in self._text_items():
            yield d

    def __iter__(self) -> Iterator[Demonstration]:
        return self._pass(False)

    def planned(self, sink: Callable[..., bool] | None = None) -> Iterator["Demonstration | Planned"]:
        """A pass as iterating makes it, with the same checks and errors, except that a text
        file whose lines are in time order comes as `Planned` (its plan and times, no
        Demonstration built; names are not renamed, as counting does not read them):
        what `tcg_bt.learning.plan_counting` counts fast. With a `sink`, such a file whose plan was seen
        and checked goes to ``sink(plan, flags, starts, ends, path)`` instead of being
        yielded, unless the sink returns False."""
        return self._pass(True, sink)

    def _pass(self, raw: bool, sink: Callable[..., bool] | None = None) -> Iterator[Any]:
        """A pass over the demonstrations (`__iter__`); `raw`: see `planned`; `sink`: planned
        files whose plan was seen and checked go to it instead (`_text_items`). One loop on
        purpose: the label checks' state (pairs checked, the first refusal, the first file
        without robot actions) is shared by YAML and text items alike and read at every file,
        and this is the per-file hot path of `tcg-bt learn` (a method call per file costs)."""
        trans = self.transitions
        direct: dict[Plan, tuple[bool, ...]] = {}  # plans a sink may take straight from
        # `_text_items`, with their transition marks
        # name -> source, to rename clashes as read_demonstrations does; a name that is in no
        # YAML file, no other file's stem and has no '@' can clash with nothing: not kept
        names: dict[str, str] = {}
        watch = self._watch
        robotless: str | None = None    # source of the first demonstration left without robot actions
        labels: set[tuple[str, bool]] = set()   # (label, transition) pairs checked, as check_labels
        refused: InputError | None = None       # the first label check_labels would refuse
        checked: set[Plan] = set()     # plans whose (label, transition) pairs are in `labels`
        self.demonstrations = 0
        # each demonstration with False (from a YAML file), None (from a text file) or its
        # plan (from a text file, its actions in the plan's order: `build_planned`); text
        # files were parsed with every transition label known, so their marks are right and
        # they have a robot action. With `raw`, a planned file comes as `Planned`.
        # the pairs in `labels` while nothing is refused nor left without robot actions (else
        # empty): `_text_items` puts a plan of these pairs only into `direct` by itself
        known: set[tuple[str, bool]] = set()
        texts = self._text_items(raw, sink, direct, known) if sink is not None else self._text_items(raw)
        for d, plan in itertools.chain(self._yaml_items(), texts):
            if plan is False:
                d = _mark(d, trans)
                if robotless is None and not any(not a.transition for a in d.actions):
                    robotless = d.source
                    known.clear()
                plan = None
            if plan is not None:        # its pairs are the plan's under `trans`: checked once
                if plan in checked:
                    pass
                elif refused is None:
                    pairs = list(zip(plan.labels, map(trans.__contains__, plan.labels)))
                    if not labels.issuperset(pairs):
                        try:
                            for label, transition in pairs:     # as check_labels, in order
                                check_label(label, transition, d.source)
                        except InputError as exc:
                            refused = exc
                            direct.clear()      # after a refusal nothing more is counted
                        labels.update(pairs)
                        if refused is None and robotless is None:
                            known.update(pairs)
                        else:
                            known.clear()
                    if refused is None:
                        checked.add(plan)
                        if robotless is None:
                            direct[plan] = tuple(map(trans.__contains__, plan.labels))
                if raw and type(d) is Planned:
                    if robotless is None and refused is None:
                        self.demonstrations += 1
                        yield d
                    continue
            elif refused is None and not labels.issuperset((a.label, a.transition) for a in d.actions):
                try:
                    check_labels([d])                   # in action order: the same first error
                except InputError as exc:
                    refused = exc
                    direct.clear()
                labels.update((a.label, a.transition) for a in d.actions)
                if refused is None and robotless is None:
                    known.update((a.label, a.transition) for a in d.actions)
                else:
                    known.clear()
            if d.name in names and names[d.name] != d.source:
                d.name = f"{d.name}@{d.source}"
                names[d.name] = d.source
            elif d.name in watch:
                names[d.name] = d.source
            if robotless is None and refused is None:   # after a refusal, read on only for the
                self.demonstrations += 1                # files' own errors, raised first
                yield d
        if refused is not None:
            raise refused
        if robotless is not None:
            raise InputError("demonstration has no non-transition (robot) action; "
                             f"transitions are {sorted(trans)}", robotless)


def iter_demonstrations(paths: Iterable[str | os.PathLike], transitions: Iterable[str] = ()
                        ) -> DemonstrationStream:
    """Read files and folders of demonstrations one at a time (see `DemonstrationStream`).

    `stream = iter_demonstrations(paths, t)` then `learn(stream, stream.transitions)`
    learns what `learn(*read_demonstrations(paths, t))` learns.
    """
    return DemonstrationStream(paths, transitions)
