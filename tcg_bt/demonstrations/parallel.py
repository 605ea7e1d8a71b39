"""Learning from a large folder on N processes (`tcg-bt learn --jobs N`).

Only reading and parsing the text files is spread over worker processes: it is the
part that grows with the corpus and needs nothing but the file and the transition
labels. The files are listed, and the YAML files read, in this process exactly as
`read_demonstrations` does; the text files are cut into contiguous runs in that same
(sorted) order, each worker parses its runs, and the parsed demonstrations are merged
back in file order, so the checks on the whole set, the renaming of clashing names and
the errors are those of one process (they run here, on the merged stream). The
demonstrations then stream into `tcg_bt.learning.learn`, whose result does not depend
on order anyway: the model is byte for byte the one a single process learns.

Whether it pays depends on the machine: this process still counts every demonstration
from what the workers send back (flat lists: for most files their plan and times, counted
by `tcg_bt.learning.plan_counting` as one process counts them), and the workers take a fraction of a
second to start, so it pays only for large folders and idle cores: `--jobs auto`
(`auto_jobs`) starts workers only then, and otherwise parses here, as one process does.

The workers are this module's own (`Workers`), not a `multiprocessing.Pool`: a worker that
dies (at start or mid-way) ends the command with an `InputError` naming the files it had,
instead of a pool waiting for ever for the lost result; Ctrl-C is this process's to take
(the workers ignore SIGINT), and whatever ends the stream early ends the workers too.
"""
from __future__ import annotations

import functools
import gc
import math
import multiprocessing
import operator
import os
import signal
import sys
from multiprocessing.connection import wait
from typing import Any, Callable, Iterable, Iterator, Sequence

from ..errors import InputError
from ..files import read_text
from .demonstration import Action, Demonstration
from .stream import DemonstrationStream
from .text_format import Planned, build_planned, parse_text, plan_of, plan_text

#: a worker parses files in runs of at most this many, so the first results come early
MAX_CHUNK = 2_000
#: `--jobs auto`: text files a worker must have for it to pay (a worker costs a fraction of
#: a second to start, and this process still counts what it sends back)
FILES_PER_WORKER = 20_000
#: `--jobs auto` starts at most this many workers
MAX_AUTO_JOBS = 8
#: seconds a worker has to end once told to (then it is killed)
STOP_SECONDS = 2.0


def _parse_chunk(job: tuple[list[str], frozenset[str]]) -> tuple[tuple[list, ...], tuple[Any, ...] | None]:
    """In a worker: parse a run of text files; stops at the first bad one and returns its
    error as plain fields (an InputError's own pickling would lose its file and line).

    The demonstrations go back packed in flat lists: a file in time order with a plan
    (`text_format.plan_text`) as the index of its sequence of keys among the
    run's and its times (starts, then ends), so that this process can count it by its plan;
    any other as its name, action count and each action's fields. Pickling dataclasses of
    named tuples cost the workers twice what parsing did, flat lists almost nothing."""
    paths, transitions = job
    kinds: list[int] = []       # per file: -1 (its fields below), else its key sequence's index
    keys: list[str] = []            # key sequences, joined by spaces
    index: dict[object, int] = {}
    times: list[float] = []
    names: list[str] = []
    counts: list[int] = []
    labels: list[str] = []
    starts: list[float] = []
    ends: list[float] = []
    flags: list[bool] = []
    indices: list[int] = []
    error = None
    enabled = gc.isenabled()
    gc.disable()        # as in the serial reader: these objects hold no cycles
    try:
        for p in paths:
            text = read_text(p, "file")
            found = plan_text(text)
            if found is not None:
                plan, s, e = found
                if (not all(map(transitions.__contains__, plan.labels))
                        and all(map(operator.lt, s, s[1:]))):
                    k = index.get(plan)
                    if k is None:
                        k = index[plan] = len(keys)
                        keys.append(plan.keys)
                    kinds.append(k)
                    times.extend(s)
                    times.extend(e)
                    continue
            d = parse_text(text, p, transitions)
            kinds.append(-1)
            names.append(d.name)
            counts.append(len(d.actions))
            for a in d.actions:
                labels.append(a.label)
                starts.append(a.start)
                ends.append(a.end)
                flags.append(a.transition)
                indices.append(a.index)
    except InputError as exc:
        error = (exc.reason, exc.path, exc.line, exc.field)
    finally:
        if enabled:
            gc.enable()
    return (kinds, keys, times, names, counts, labels, starts, ends, flags, indices), error


def _unpack(packed: tuple[list, ...], sources: list[str]) -> Iterator[Demonstration]:
    """The worker's demonstrations sent as fields, as `parse_text` made them (labels
    interned here)."""
    names, counts, labels, starts, ends, flags, indices = packed
    make = functools.partial(tuple.__new__, Action)      # Action._make without its Python frame
    actions = list(map(make, zip(map(sys.intern, labels), starts, ends, flags, indices)))
    i = 0
    for name, n, source in zip(names, counts, sources):
        yield Demonstration(name=name, actions=actions[i:i + n], source=source)
        i += n


def _context():
    # spawn: each worker is a fresh interpreter, never a fork of a caller that may hold
    # threads and locks (a ROS node, a test runner), and nothing is shared between one
    # `Workers` and the next (a fork server is one per process: once its socket's folder is
    # gone, every later --jobs in that process failed)
    return multiprocessing.get_context("spawn")


def _cpu_seconds() -> float:
    """This process's CPU time (user + system): what a worker reports as it ends."""
    import resource
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _serve(conn, parse: Callable[[Any], Any]) -> None:
    """A worker's loop: `parse` each job received and send back its result; on None, send
    its CPU seconds and end. SIGINT is ignored: a Ctrl-C reaches the whole process group,
    and it is the parent's to take (it ends the workers)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        while True:
            job = conn.recv()
            if job is None:
                conn.send(_cpu_seconds())
                return
            conn.send(parse(job))
    except (EOFError, OSError):     # the parent went away: nothing to send it
        return


def _how_it_ended(process) -> str:
    code = process.exitcode
    if code is None:
        return "stopped answering"
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with status {code}"


class Workers:
    """`n` worker processes, each on its own pipe with one job at a time, jobs handed out
    in turn: `map(jobs)` yields `parse(job)` in the order of `jobs`.

    A worker that ends before it has answered (an import that fails in it, a crash, the
    out-of-memory killer) is an `InputError` on `--jobs` naming the job it had (`describe`),
    never a wait for ever; `stop()` ends every worker (SIGTERM, then SIGKILL) and is what
    leaving the `with` block does, however it is left (an error, Ctrl-C, a consumer that
    stops early). `cpu_s`: the workers' CPU seconds, as each reported it on a normal end
    (`finish()`; each reports its own as it ends, so the figure does not depend on which
    children `RUSAGE_CHILDREN` has waited for)."""

    def __init__(self, n: int, parse: Callable[[Any], Any]):
        ctx = _context()
        self._procs: list = []
        self._conns: list = []
        self.cpu_s = 0.0
        try:
            for _ in range(n):
                mine, theirs = ctx.Pipe()
                process = ctx.Process(target=_serve, args=(theirs, parse), daemon=True,
                                      name="tcg-bt --jobs worker")
                process.start()
                theirs.close()
                self._procs.append(process)
                self._conns.append(mine)
        except BaseException:
            self.stop()
            raise

    def __enter__(self) -> "Workers":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    @property
    def pids(self) -> list[int]:
        return [p.pid for p in self._procs]

    def map(self, jobs: Sequence[Any], describe: Callable[[int], str]) -> Iterator[Any]:
        n = len(self._procs)
        for w in range(min(n, len(jobs))):
            self._send(w, jobs[w], describe(w))
        for i in range(len(jobs)):
            w = i % n
            result = self._receive(w, describe(i))
            if i + n < len(jobs):       # the worker's next job, before this result is used
                self._send(w, jobs[i + n], describe(i + n))
            yield result

    def finish(self) -> float:
        """Tell each worker to end, collect its CPU seconds, wait for it; `cpu_s`."""
        for w in range(len(self._procs)):
            self._send(w, None, "its CPU time")
            self.cpu_s += self._receive(w, "its CPU time")
        for p in self._procs:
            p.join(STOP_SECONDS)
        return self.cpu_s

    def stop(self) -> None:
        """End every worker still running, and wait for it (killed if it takes too long)."""
        for p in self._procs:
            if p.exitcode is None:
                p.terminate()
        for p in self._procs:
            p.join(STOP_SECONDS)
            if p.exitcode is None:
                p.kill()
                p.join(STOP_SECONDS)
        for c in self._conns:
            c.close()
        self._conns, self._procs = [], []

    def _send(self, w: int, job: Any, what: str) -> None:
        try:
            self._conns[w].send(job)
        except OSError:     # its end of the pipe closed: it has ended
            raise self._died(w, what) from None

    def _receive(self, w: int, what: str) -> Any:
        conn, process = self._conns[w], self._procs[w]
        wait([conn, process.sentinel])
        try:
            if conn.poll():
                return conn.recv()
        except (EOFError, OSError):     # it ended half-way through its answer
            pass
        raise self._died(w, what)

    def _died(self, w: int, what: str) -> InputError:
        process = self._procs[w]
        process.join(STOP_SECONDS)
        return InputError(f"a worker process (pid {process.pid}) {_how_it_ended(process)} while "
                          f"parsing {what}: nothing was learned (without --jobs the files are "
                          f"parsed in this process)", field="--jobs")


def auto_jobs(files: int, cpus: int | None = None, load: float | None = None) -> int:
    """The processes `--jobs auto` parses `files` text files on: 1 (this process alone)
    unless each worker gets `FILES_PER_WORKER` files and there are idle cores for it besides
    this process's (which counts what they send back). The cores are those this process may
    run on (`os.sched_getaffinity`), idle as far as the one-minute load average says
    (`os.getloadavg`; not known: none idle). At least 2 workers when any, at most
    `MAX_AUTO_JOBS`: one worker would only move the parsing, not share it."""
    if cpus is None:
        try:
            cpus = len(os.sched_getaffinity(0))
        except (AttributeError, OSError):
            cpus = os.cpu_count() or 1
    if load is None:
        try:
            load = os.getloadavg()[0]
        except (AttributeError, OSError):
            load = float(cpus)
    idle = math.floor(cpus - load) - 1          # a core is this process's
    n = min(idle, files // FILES_PER_WORKER, MAX_AUTO_JOBS)
    return n if n >= 2 else 1


class ParallelStream(DemonstrationStream):
    """`iter_demonstrations` with the text files parsed on `jobs` processes (`"auto"`:
    `auto_jobs` of the number of text files).

    Yields the same demonstrations in the same order and raises the same errors. `jobs`
    is the number chosen (for `text_files` files); `worker_cpu_s` the CPU seconds the workers reported (all passes).
    `parse` is what a worker runs on a run of files (a module-level function: it is pickled
    by name)."""

    parse = staticmethod(_parse_chunk)

    def __init__(self, paths: Iterable[str | os.PathLike], transitions: Iterable[str] = (),
                 jobs: int | str = 2):
        if jobs != "auto" and (not isinstance(jobs, int) or isinstance(jobs, bool) or jobs < 1):
            raise InputError(f"--jobs must be a whole number >= 1 or auto, got {jobs}", field="--jobs")
        super().__init__(paths, transitions)
        self.text_files = len(self._text)       # what a worker would parse
        self.jobs = auto_jobs(self.text_files) if jobs == "auto" else jobs
        self.worker_cpu_s = 0.0
        self.worker_pids: list[int] = []    # of the latest pass

    def _chunks(self) -> list[list[str]]:
        files = self._text
        size = min(MAX_CHUNK, max(1, math.ceil(len(files) / (4 * self.jobs))))
        return [files[i:i + size] for i in range(0, len(files), size)]

    def _text_items(self, raw: bool = False, sink=None, direct=None, known=None
                    ) -> Iterator[tuple[Demonstration, None]]:
        if self.jobs == 1 or len(self._text) < 2:       # one process's own pass, as it is
            return super()._text_items(raw, sink, direct, known)
        return self._parallel_items(raw, sink, direct)

    def _parallel_items(self, raw: bool, sink, direct) -> Iterator[tuple[Demonstration, None]]:
        trans = frozenset(self.transitions)
        flags_of: dict[object, tuple[bool, ...]] = {}
        stems = iter(self._stems)
        chunks = self._chunks()

        def describe(i: int) -> str:
            c = chunks[i]
            return c[0] if len(c) == 1 else f"{len(c)} files, {c[0]} to {c[-1]}"
        with Workers(min(self.jobs, len(self._text)), self.parse) as workers:
            self.worker_pids = workers.pids
            results = workers.map([(c, trans) for c in chunks], describe)
            for chunk, (packed, error) in zip(chunks, results):
                kinds, keys, times, *fields = packed
                plans = [plan_of(k) for k in keys]     # this process's plans of them
                # the files sent as fields, for the ones whose kind is -1
                others = _unpack(fields, [p for p, k in zip(chunk, kinds) if k < 0])
                at = 0
                for p, k, stem in zip(chunk, kinds, stems):
                    if k < 0:
                        yield next(others), None
                        continue
                    plan = plans[k]
                    n = len(plan.labels)
                    starts, ends = tuple(times[at:at + n]), tuple(times[at + n:at + 2 * n])
                    at += 2 * n
                    flags = flags_of.get(plan)
                    if flags is None:
                        flags = flags_of[plan] = tuple(map(trans.__contains__, plan.labels))
                    if not raw:
                        yield build_planned(plan, starts, ends, flags, p, stem)
                    elif not (sink is not None and plan in direct and sink(plan, flags, starts, ends, p)):
                        yield tuple.__new__(Planned, (plan, flags, starts, ends, p)), plan
                    else:
                        self.demonstrations += 1
                if error is not None:
                    raise InputError(*error)
            self.worker_cpu_s += workers.finish()


def read_parallel(paths: Iterable[str | os.PathLike], transitions: Iterable[str] = (), jobs: int | str = 2
                  ) -> tuple[list[Demonstration], set[str]]:
    """`read_demonstrations` with the text files parsed on `jobs` processes: the same
    demonstrations in the same order, the same transitions, the same errors."""
    stream = ParallelStream(paths, transitions, jobs)
    return list(stream), stream.transitions


def learn_parallel(paths: Iterable[str | os.PathLike], transitions: Iterable[str] = (), jobs: int | str = 2,
                   **options):
    """Parse on `jobs` processes into `tcg_bt.learning.learn(stream, transitions, **options)`,
    which counts one demonstration at a time as they come back."""
    from ..learning import learn
    stream = ParallelStream(paths, transitions, jobs)
    return learn(stream, stream.transitions, **options)
