"""Benchmarks that print figures (`tcg-bt bench`); they never fail on a time.

`--quick` runs small sizes for CI and checks that every result is right (models
learned, decisions taken, sessions ending), never how fast it was.
"""
from __future__ import annotations

import gc

import os
import platform
import statistics
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path
from typing import Any, Callable

from ..demonstrations import iter_demonstrations, list_files, read_demonstrations
from ..learning import learn
from ..model import dumps

SIZES = (123, 1_000, 10_000, 100_000)
QUICK_SIZES = (123, 1_000)
JOBS = 2            # processes of the forced `learn --jobs` figure
STARTUP_SIZE = 1_000    # demonstrations of the `tcg-bt learn` start-up figure
LONG_ROBOT = 10_000     # robot actions of the long demonstration (a model's most: MAX_ACTIONS)
LONG_RESPONSES = 3      # ... responses after each, a few of them close enough to merge
IMPORT_TOP = 12         # modules of `python -X importtime` in the output


def machine() -> str:
    return (f"{platform.machine()} {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"{platform.system()} {platform.release()}")


def _median_time(fn: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    times, result = [], None
    for _ in range(repeats):
        gc.collect()
        t = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), result


def read_only(paths) -> int:
    """The learning yardstick: list, read and split the same files, nothing else.

    Whatever the machine, the disk and the interpreter, learning cannot be cheaper than
    this, so `learn_vs_read` is a figure that travels between machines."""
    tokens = 0
    for f in list_files(paths)[0]:
        with open(f, encoding="utf-8") as fh:
            tokens += len(fh.read().split())
    return tokens


def _cpu_s() -> float:
    import resource
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _parallel_learn(folder, trans, jobs):
    """`learn --jobs`: the model, the stream (its `jobs`, its workers' CPU seconds)."""
    from ..demonstrations.parallel import ParallelStream
    stream = ParallelStream([folder], trans, jobs)
    return learn(stream, stream.transitions), stream


def _peak_mib(fn: Callable[[], Any]) -> float:
    gc.collect()
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


_LEARNING_FIGURES = ("learn_s", "read_s", "learn_vs_read", "parse_vs_read", "model_bytes",
                     "learn_jobs_s", "learn_jobs_cpu_s", "learn_one_cpu_s", "learn_jobs_auto_s",
                     "learn_jobs_auto_vs_one", "learn_jobs_auto_cpu_vs_one", "learn_jobs_auto_workers",
                     "learn_peak_mib_per_size", "learn_list_peak_mib_per_size",
                     "read_stream_peak_mib_per_size", "count_fit_stream_peak_mib_per_size")


def bench_learning(sizes=SIZES, log=print, memory_sizes=None) -> dict[str, Any]:
    """Seconds to read text demonstration files and learn, against the read-only pass over
    the same files in the same run, peak memory, model size. `parse_vs_read` is the share
    of the reader: the stream of demonstrations parsed, nothing kept, nothing learned.

    Learning reads through `iter_demonstrations` (one demonstration at a time) and gives
    the model of `learn(*read_demonstrations(...))`, which is checked. Peak memory
    (tracemalloc, Python's heap) is measured for the sizes in `memory_sizes` (default:
    10,000 and 100,000 when given, else the largest), for streaming and for the whole
    list, plus the floor of streaming alone (reading with nothing kept). Each figure is a
    dict by size (its key a string)."""
    from sim_humans.operator import TRANSITIONS, generate, write_set
    trans = TRANSITIONS["object_naming"]
    if memory_sizes is None:
        memory_sizes = [n for n in sizes if n in (10_000, 100_000)] or [max(sizes)]
    out: dict[str, dict] = {name: {} for name in _LEARNING_FIGURES}
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            folder = Path(tmp) / str(n)
            write_set(generate("object_naming", n, seed=7), folder, fmt="text", transitions=trans)
            ways = _ways_to_learn(folder, trans)
            key = str(n)
            model = _learning_rounds(ways, 5 if n <= 10_000 else 3, out, key)
            text = dumps(model)
            out["model_bytes"][key] = len(text.encode())
            assert model.summary["demonstrations"] == n
            if n <= 10_000:
                assert dumps(ways.list_learn()) == text, "streamed and listed learning must give one model"
            msg = (f"  learn {n:>7} demonstrations: {out['learn_s'][key]:7.3f} s, read-only pass "
                   f"{out['read_s'][key]:.3f} s -> {out['learn_vs_read'][key]:.2f}x (parsing alone "
                   f"{out['parse_vs_read'][key]:.2f}x), model {out['model_bytes'][key]} bytes; --jobs "
                   f"auto ({out['learn_jobs_auto_workers'][key]} process(es)) {out['learn_jobs_auto_s'][key]:.3f}"
                   f" s -> {out['learn_jobs_auto_vs_one'][key]:.2f}x one process (CPU with its "
                   f"workers' {out['learn_jobs_auto_cpu_vs_one'][key]:.2f}x)")
            if n == max(sizes):
                msg += _forced_jobs(ways, text, out, key)
            if n in memory_sizes:
                msg += _learning_peaks(ways, text if n <= 10_000 else None, out, key)
            log(msg)
    return {**out, "learn_peak_mib": max(out["learn_peak_mib_per_size"].values(), default=None),
            "learn_jobs": JOBS}


def _ways_to_learn(folder: Path, trans) -> Any:
    """The ways `bench_learning` reads and learns one folder, as functions of no argument."""
    from types import SimpleNamespace

    def stream_learn():
        stream = iter_demonstrations([folder], trans)
        return learn(stream, stream.transitions)

    def list_learn():
        return learn(*read_demonstrations([folder], trans))

    def stream_count():
        # what learn would hold if it took the stream as it comes (counting is one
        # demonstration at a time; the learning-time checks, which hold the list, aside)
        from ..learning import fit
        from ..learning.statistics import count
        stream = iter_demonstrations([folder], trans)
        return fit(count(stream, stream.transitions, 0.05))

    def stream_only():
        for _ in iter_demonstrations([folder], trans):
            pass
    return SimpleNamespace(stream_learn=stream_learn, list_learn=list_learn, stream_count=stream_count,
                           stream_only=stream_only, read=lambda: read_only([folder]),
                           jobs=lambda jobs: _parallel_learn(folder, trans, jobs))


def _learning_rounds(ways, repeats: int, out: dict[str, dict], key: str):
    """Rounds of the read-only pass, parsing alone, learning and `--jobs auto`, interleaved
    (a load on the machine hits all alike): their medians and ratios into `out[...][key]`;
    returns the model learned."""
    ways.read()         # the files in the page cache for all, as for a user
    times: dict[str, list[float]] = {k: [] for k in ("read", "parse", "learn", "learn_cpu", "auto",
                                                     "auto_cpu")}
    model = amodel = astream = None
    for _ in range(repeats):
        times["read"].append(_median_time(ways.read, 1)[0])
        times["parse"].append(_median_time(ways.stream_only, 1)[0])
        c0 = _cpu_s()
        t, model = _median_time(ways.stream_learn, 1)
        times["learn_cpu"].append(_cpu_s() - c0)
        times["learn"].append(t)
        # `--jobs auto`: its choice made afresh each time, as each command makes it; its
        # CPU seconds with its workers' (as each reported them)
        c0 = _cpu_s()
        t, (amodel, astream) = _median_time(lambda: ways.jobs("auto"), 1)
        times["auto_cpu"].append(_cpu_s() - c0 + astream.worker_cpu_s)
        times["auto"].append(t)
    assert dumps(amodel) == dumps(model), "--jobs auto must learn the model of one process"
    med = {k: statistics.median(v) for k, v in times.items()}
    out["learn_s"][key] = round(med["learn"], 4)
    out["read_s"][key] = round(med["read"], 5)
    out["learn_vs_read"][key] = round(med["learn"] / med["read"], 2)
    out["parse_vs_read"][key] = round(med["parse"] / med["read"], 2)
    out["learn_jobs_auto_s"][key] = round(med["auto"], 4)
    out["learn_jobs_auto_vs_one"][key] = round(med["auto"] / med["learn"], 2)
    out["learn_jobs_auto_cpu_vs_one"][key] = round(med["auto_cpu"] / med["learn_cpu"], 2)
    out["learn_jobs_auto_workers"][key] = astream.jobs
    return model


def _forced_jobs(ways, text: str, out: dict[str, dict], key: str) -> str:
    """Learning forced onto `JOBS` worker processes: the same model, how long, what CPU (with
    the workers' as they reported it) against one process's."""
    c0 = _cpu_s()
    _median_time(ways.stream_learn, 1)
    out["learn_one_cpu_s"][key] = round(_cpu_s() - c0, 3)
    c0 = _cpu_s()
    t, (pmodel, pstream) = _median_time(lambda: ways.jobs(JOBS), 1)
    out["learn_jobs_cpu_s"][key] = round(_cpu_s() - c0 + pstream.worker_cpu_s, 3)
    assert dumps(pmodel) == text, "--jobs must learn the model of one process"
    out["learn_jobs_s"][key] = round(t, 4)
    return (f"; --jobs {JOBS}: {t:.3f} s, CPU {out['learn_jobs_cpu_s'][key]:.2f} s with the workers' "
            f"(one process: {out['learn_one_cpu_s'][key]:.2f} s)")


def _learning_peaks(ways, text: str | None, out: dict[str, dict], key: str) -> str:
    """Peak memory of learning streamed, from the whole list, of count+fit and of reading
    alone; `text`: the model count+fit must give (None: not checked)."""
    peaks = {name: round(_peak_mib(fn), 1) for name, fn in (
        ("learn_peak_mib_per_size", ways.stream_learn), ("learn_list_peak_mib_per_size", ways.list_learn),
        ("read_stream_peak_mib_per_size", ways.stream_only),
        ("count_fit_stream_peak_mib_per_size", ways.stream_count))}
    for name, mib in peaks.items():
        out[name][key] = mib
    if text is not None:
        assert dumps(ways.stream_count()) == text, "count+fit must give learn's model"
    return (f"; peak {peaks['learn_peak_mib_per_size']} MiB (whole list: "
            f"{peaks['learn_list_peak_mib_per_size']} MiB, streamed into count+fit: "
            f"{peaks['count_fit_stream_peak_mib_per_size']} MiB, reading alone: "
            f"{peaks['read_stream_peak_mib_per_size']} MiB)")


def long_demonstration(robot: int, responses: int) -> str:
    """The text of one long session: `robot` robot actions (three labels in turn), each
    followed by `responses` responses (CORRECT or INCORRECT, drawn with a fixed seed) 0.3 s
    apart, some close enough to merge: the kind of file that one long recording makes."""
    import random
    rng = random.Random(3)
    counts: dict[str, int] = {}
    lines, t = [], 0.0
    for i in range(robot):
        for label, s, e in [(("PROMPT", "ASK", "REWARD")[i % 3], t, t + 1.0)] + [
                ("CORRECT" if rng.random() < 0.7 else "INCORRECT", t + 1.2 + 0.6 * j, t + 1.5 + 0.6 * j)
                for j in range(responses)]:
            k = counts.get(label, 0)
            counts[label] = k + 1
            lines.append(f"{label}_{k}_s {s:.3f}\n{label}_{k}_e {e:.3f}\n")
        t += 0.6 * responses + 2.0
    return "".join(lines)


def bench_long_demonstration(log=print, quick=False) -> dict[str, Any]:
    """Learning one long demonstration (`long_demonstration`: `LONG_ROBOT` robot actions,
    the most a model may hold, a tenth with `quick`): its peak memory (tracemalloc, Python's
    heap, reading included) as a multiple of the file's bytes (`learn_long_peak_vs_bytes`;
    issue 23's target: 4x plus a fixed part), and its CPU seconds per MB."""
    from ..model import checked_dumps
    robot = LONG_ROBOT // 10 if quick else LONG_ROBOT
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "long.txt"
        path.write_text(long_demonstration(robot, LONG_RESPONSES))
        size = path.stat().st_size
        trans = ("CORRECT", "INCORRECT")

        def learn_it():
            stream = iter_demonstrations([path], trans)
            return learn(stream, stream.transitions)
        c0 = _cpu_s()
        model = learn_it()
        cpu = _cpu_s() - c0
        checked_dumps(model)        # a model that saves and loads
        peak = _peak_mib(learn_it) * 2**20
    ratio = round(peak / size, 2)
    log(f"  learn one demonstration of {robot:,} robot actions ({size / 1e6:.1f} MB): peak "
        f"{peak / 2**20:.1f} MiB -> {ratio}x its bytes; {cpu:.2f} s CPU ({cpu / (size / 1e6):.2f} s per MB)")
    return {"learn_long_bytes": size, "learn_long_peak_mib": round(peak / 2**20, 1),
            "learn_long_peak_vs_bytes": ratio, "learn_long_cpu_s": round(cpu, 3)}


def _import_times(stderr: str) -> list[tuple[str, float, float]]:
    """`python -X importtime`'s lines: (module, self ms, cumulative ms), each module once."""
    out = []
    for line in stderr.splitlines():
        if not line.startswith("import time:"):
            continue
        fields = line[len("import time:"):].split("|")
        if len(fields) != 3 or not fields[0].strip().isdigit():
            continue            # the header
        out.append((fields[2].strip(), int(fields[0]) / 1e3, int(fields[1]) / 1e3))
    return out


def bench_startup(log=print, quick=False, n: int = STARTUP_SIZE) -> dict[str, Any]:
    """`tcg-bt learn` of n demonstrations as a command (a process of its own, its bytecode
    cached as an installed package has it) against learning them in this process plus a
    bare `python -c pass`: what starting the command costs. Also `tcg-bt --help` and
    `show`, and `python -X importtime`'s top entries (by self time) for `tcg-bt learn`.
    Rounds interleaved; medians."""
    import subprocess
    from sim_humans.operator import TRANSITIONS, generate, write_set
    trans = TRANSITIONS["object_naming"]
    rounds = 3 if quick else 7
    with tempfile.TemporaryDirectory() as tmp:
        folder, out = Path(tmp) / "demos", Path(tmp) / "model.yaml"
        write_set(generate("object_naming", n, seed=7), folder, fmt="text", transitions=trans)
        env = dict(os.environ, PYTHONPYCACHEPREFIX=str(Path(tmp) / "pycache"))
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        command = [sys.executable, "-c", "import sys; from tcg_bt.programs.cli import main; sys.exit(main())"]
        runs = {"bare": [sys.executable, "-c", "pass"],
                "learn": command + ["learn", str(folder), "--transitions", ",".join(trans), "-o", str(out)],
                "help": command + ["--help"], "show": command + ["show", str(out)]}

        def wall(argv) -> float:
            """Seconds of the command; its CPU seconds into `cpu` (steadier on a busy machine)."""
            import resource
            c = resource.getrusage(resource.RUSAGE_CHILDREN)
            t = time.perf_counter()
            subprocess.run(argv, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            t = time.perf_counter() - t
            d = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu.setdefault(argv[-1] if argv is runs["bare"] else tuple(argv), []).append(
                d.ru_utime + d.ru_stime - c.ru_utime - c.ru_stime)
            return t

        def in_process() -> float:
            stream = iter_demonstrations([folder], trans)
            c = _cpu_s()
            t = _median_time(lambda: learn(stream, stream.transitions), 1)[0]
            cpu.setdefault("in_process", []).append(_cpu_s() - c)
            return t
        cpu: dict[Any, list[float]] = {}
        # the first learning in a fresh process, timed inside it after its imports: what the
        # command cannot avoid (no plan of the set remembered yet), start-up aside
        cold_code = ("import sys, time\nfrom tcg_bt.demonstrations import iter_demonstrations\n"
                     "from tcg_bt.learning import learn\nt = time.perf_counter()\n"
                     "s = iter_demonstrations([sys.argv[1]], sys.argv[2].split(','))\n"
                     "learn(s, s.transitions)\nprint(time.perf_counter() - t)\n")
        runs_cold = [sys.executable, "-c", cold_code, str(folder), ",".join(trans)]

        def cold() -> float:
            return float(subprocess.run(runs_cold, env=env, check=True, capture_output=True,
                                        text=True).stdout)
        for argv in runs.values():      # the bytecode compiled and cached, the files in the page cache
            wall(argv)
        cpu.clear()
        times: dict[str, list[float]] = {k: [] for k in [*runs, "in_process", "cold"]}
        for _ in range(rounds):
            for k, argv in runs.items():
                times[k].append(wall(argv))
            times["in_process"].append(in_process())
            times["cold"].append(cold())
        med = {k: statistics.median(v) for k, v in times.items()}
        probe = subprocess.run([sys.executable, "-X", "importtime", *runs["learn"][1:]], env=env,
                               capture_output=True, text=True, check=True)
    imports = _import_times(probe.stderr)
    top = sorted(imports, key=lambda m: -m[1])[:IMPORT_TOP]
    vs = med["learn"] / (med["in_process"] + med["bare"])
    vs_cold = med["learn"] / (med["cold"] + med["bare"])
    cpu_med = {k: statistics.median(v) for k, v in cpu.items()}
    vs_cpu = cpu_med[tuple(runs["learn"])] / (cpu_med["in_process"] + cpu_med["pass"])
    log(f"  tcg-bt learn {n:,} demonstrations: {med['learn']:.3f} s as a command, in-process "
        f"{med['in_process']:.3f} s + bare interpreter {med['bare']:.3f} s -> {vs:.2f}x (the first "
        f"learning of a process {med['cold']:.3f} s -> {vs_cold:.2f}x; in CPU seconds "
        f"{cpu_med[tuple(runs['learn'])]:.3f} / ({cpu_med['in_process']:.3f} + {cpu_med['pass']:.3f}) "
        f"-> {vs_cpu:.2f}x); "
        f"--help {med['help']:.3f} s, show {med['show']:.3f} s")
    log(f"  imports of tcg-bt learn: {sum(m[1] for m in imports):.1f} ms in all; top: "
        + ", ".join(f"{name} {ms:.1f}" for name, ms, _ in top[:6]) + " ms")
    return {"startup_learn_s": round(med["learn"], 4), "startup_in_process_s": round(med["in_process"], 4),
            "startup_bare_s": round(med["bare"], 4), "startup_help_s": round(med["help"], 4),
            "startup_show_s": round(med["show"], 4), "learn_cli_vs_inprocess": round(vs, 2),
            "startup_in_process_first_s": round(med["cold"], 4),
            "learn_cli_vs_first_inprocess": round(vs_cold, 2), "learn_cli_cpu_vs_inprocess": round(vs_cpu, 2),
            "startup_size": n, "import_total_ms": round(sum(m[1] for m in imports), 1),
            "import_top": [[name, round(ms, 2), round(cum, 2)] for name, ms, cum in top]}


def _plain_selector(model, clock):
    """The decision yardstick: a plain py_trees Selector over the same robot leaves, whose
    first child (the start action) runs for ever, so every tick visits it and returns."""
    import py_trees
    from ..bt import NaoAction, SimExecutor
    ex = SimExecutor(1e9)
    acts = {a: NaoAction(a, clock=clock, executor=ex, model=model) for a in model.actions}
    start = model.start_node
    order = [acts[start]] + [b for a, b in acts.items() if a != start]
    sel = py_trees.composites.Selector("plain", memory=False, children=order)
    sel.setup_with_descendants()
    return sel, acts


def _tick_yardstick() -> Callable[[int], list[int]]:
    """`ticks(n)`: n plain py_trees Selector ticks over the object-naming leaves (`_plain_selector`),
    each timed alone (ns): the yardstick of every decision figure."""
    from ..clock import SimClock
    from ..demonstrations import read_demonstrations as read
    data = Path(__file__).parent.parent / "data" / "object_naming"
    model = learn(*read([data / "train"], ("CORRECT", "INCORRECT")))
    clock = SimClock()
    plain, _ = _plain_selector(model, clock)
    plain.tick_once()
    clock_ns = time.perf_counter_ns

    def ticks(n: int) -> list[int]:
        out = []
        for _ in range(n):
            clock.advance(0.01)
            t0 = clock_ns()
            plain.tick_once()
            out.append(clock_ns() - t0)
        assert plain.status.value == "RUNNING"
        return out
    return ticks


LENGTHS = (1, 2, 4, 8, 16, 32, 64)    # the k of `bench_session_length`
LOOP_LENGTH = LENGTHS[-1] + 1         # robot actions of its sessions


def _loop_model():
    """A task whose sessions are LOOP_LENGTH actions long: the robot ASKs, the person answers
    MORE (ask again), the last question is not answered (the end); 30 demonstrations, so that
    the model has perception statistics (answers last 0.4-0.9 s)."""
    from ..demonstrations import parse_text
    demos = []
    for n in range(30):
        lines, t = [], 0.0
        for i in range(LOOP_LENGTH):
            d = 0.4 + 0.5 * ((i * 7 + n * 13) % 29) / 28
            lines += [f"ASK_{i}_s {t:.3f}", f"ASK_{i}_e {t + 1.0:.3f}"]
            if i < LOOP_LENGTH - 1:
                lines += [f"MORE_{i}_s {t + 1.2:.3f}", f"MORE_{i}_e {t + 1.2 + d:.3f}"]
            t += 1.2 + d + 0.3
        demos.append(parse_text("\n".join(lines) + "\n", f"loop_{n:02d}.txt", ("MORE",)))
    return learn(demos, ("MORE",))


def bench_session_length(log=print, rounds: int = 20) -> dict[str, Any]:
    """The cost of a decision by the number k of robot actions before it, in sessions of
    LOOP_LENGTH actions with the perception model on: during every action a short doubtful
    fragment (a weak response, `PerceptionFilter.weak`, set aside: begun where answers may
    begin, and far enough from the real answer not to merge with it) and the real answer. Each
    p50 is also a ratio to the plain Selector tick (`_tick_yardstick`), timed in between the
    rounds (a round: an untimed session, a timed one, 200 ticks); `decision_k64_vs_k1` is the
    ratio of the p50s at the two ends."""
    from ..observation import Observation
    from ..policy import PolicySelector
    model = _loop_model()
    ticks = _tick_yardstick()
    clock_ns = time.perf_counter_ns
    by_k: dict[int, list[int]] = {k: [] for k in LENGTHS}
    tick_ns: list[int] = []
    weak_notes = 0

    def session(timed: bool) -> None:
        nonlocal weak_notes
        sel = PolicySelector(model)
        d = sel.start(0.0)
        t, k = 0.0, 0
        while d.action is not None:      # the last question unanswered ends the session
            k += 1
            label = d.action
            sel.action_started(label, t)
            if k < LOOP_LENGTH:
                sel.observe(Observation("MORE", t + 0.45, t + 0.85, confidence=0.3, id=(k, 0)))
            sel.action_ended(label, t + 1.0)
            if k < LOOP_LENGTH:
                sel.observe(Observation("MORE", t + 1.4, t + 2.0, confidence=0.9, id=(k, 1)))
            d = None
            while d is None:
                t = max(t, sel.deadline)
                t0 = clock_ns()
                d = sel.step(t)
                if d is not None and timed and k in by_k:
                    by_k[k].append(clock_ns() - t0)
            weak_notes += timed and "set aside weak" in d.reason
        assert k == LOOP_LENGTH and sel.outcome == "success", "a long session must run to its end"
    for _ in range(rounds):
        session(False)      # after the ticks, so that k = 1 is not the only decision timed cold
        session(True)
        tick_ns += ticks(200)
    assert weak_notes >= rounds * (LOOP_LENGTH - 1), "the fragments must be weak responses set aside"
    tick = statistics.median(tick_ns)
    p50 = {k: statistics.median(by_k[k]) for k in LENGTHS}
    vs = {str(k): round(p50[k] / tick, 2) for k in LENGTHS}
    flat = round(p50[LENGTHS[-1]] / p50[LENGTHS[0]], 2)
    log("  decision by session length (perception on, weak fragments): "
        + ", ".join(f"k={k} {p50[k] / 1e3:.1f} us ({vs[str(k)]}x)" for k in LENGTHS)
        + f"; k={LENGTHS[-1]} / k=1 -> {flat:.2f}x")
    return {"decision_by_k_us": {str(k): round(p50[k] / 1e3, 2) for k in LENGTHS},
            "decision_by_k_vs_tick": vs, "decision_k64_vs_k1": flat,
            "decision_by_k_tick_p50_us": round(tick / 1e3, 2)}


def bench_decisions(log=print, rounds: int = 20) -> dict[str, Any]:
    """Latency of `PolicySelector.step` when it decides, over replays of the validation set,
    against a plain py_trees Selector tick timed the same way (one call at a time) in
    between the replays: `decision_vs_tick` is the median over the rounds of each round's
    ratio of medians (a round: one replay of the validation set, then 200 ticks)."""
    from ..clock import SimClock
    from ..policy import PolicySelector
    from ..replay import replay_one
    from ..demonstrations import read_demonstrations as read
    data = Path(__file__).parent.parent / "data" / "object_naming"
    model = learn(*read([data / "train"], ("CORRECT", "INCORRECT")))
    demos, _ = read([data / "validation"], model.transitions)
    clock = SimClock()
    plain, _ = _plain_selector(model, clock)
    plain.tick_once()
    samples: list[int] = []
    ticks: list[int] = []
    clock_ns = time.perf_counter_ns

    class Timed(PolicySelector):
        def step(self, t):
            t0 = clock_ns()
            d = super().step(t)
            if d is not None:
                samples.append(clock_ns() - t0)
            return d
    reproduced = 0
    round_ratios = []       # per round, so that each ratio compares figures taken moments apart
    for _ in range(rounds):
        first, first_tick = len(samples), len(ticks)
        for demo in demos:
            reproduced += replay_one(model, demo, selector=Timed(model)).match
        for _ in range(200):
            clock.advance(0.01)
            t0 = clock_ns()
            plain.tick_once()
            ticks.append(clock_ns() - t0)
        round_ratios.append(statistics.median(samples[first:]) / statistics.median(ticks[first_tick:]))
    assert reproduced == rounds * len(demos), "replay of the validation set must reproduce every session"
    assert plain.status.value == "RUNNING"
    s, k = sorted(samples), sorted(ticks)
    p50, p99 = s[len(s) // 2] / 1e3, s[int(len(s) * 0.99)] / 1e3
    t50, t99 = k[len(k) // 2] / 1e3, k[int(len(k) * 0.99)] / 1e3
    ratio = statistics.median(round_ratios)
    log(f"  decision latency over {len(s)} decisions: p50 {p50:.1f} us, p99 {p99:.1f} us; "
        f"plain Selector tick p50 {t50:.1f} us, p99 {t99:.1f} us -> {ratio:.2f}x (p99 {p99 / t99:.2f}x)")
    return {"decision_p50_us": round(p50, 2), "decision_p99_us": round(p99, 2), "decisions_timed": len(s),
            "plain_tick_p50_us": round(t50, 2), "plain_tick_p99_us": round(t99, 2),
            "decision_vs_tick": round(ratio, 2), "decision_p99_vs_tick": round(p99 / t99, 2)}


def _shipped_model(task: str):
    from ..bt.loading import default_model
    return default_model(task)


def bench_ticks(log=print, quick=False) -> dict[str, Any]:
    """Per-tick cost of a TCGSelector with no decision due, against a plain py_trees
    Selector over the same kind of leaves, measured alternately in the same run."""
    from ..bt import NaoAction, SimExecutor, TCGSelector
    from ..clock import SimClock
    model = _shipped_model("object_naming")
    ticks = 2_000 if quick else 20_000

    def leaves(clock):
        # the first action lasts for ever: its subtree is RUNNING, no decision comes due
        ex = SimExecutor(1e9)
        return {a: NaoAction(a, clock=clock, executor=ex, model=model) for a in model.actions}

    def make_tcg():
        clock = SimClock()
        tcg = TCGSelector("tcg", model, leaves(clock), clock)
        tcg.setup_with_descendants()
        return tcg, clock

    def make_plain():
        clock = SimClock()
        return _plain_selector(model, clock)[0], clock

    def per_tick(tree, clock) -> float:
        tree.tick_once()
        t0 = time.perf_counter()
        for _ in range(ticks):
            clock.advance(0.01)
            tree.tick_once()
        return (time.perf_counter() - t0) / ticks

    tcg_times, plain_times = [], []
    for _ in range(5):
        plain_times.append(per_tick(*make_plain()))
        tcg_times.append(per_tick(*make_tcg()))
    tcg_us, plain_us = statistics.median(tcg_times) * 1e6, statistics.median(plain_times) * 1e6
    ratio = tcg_us / plain_us
    log(f"  tick with no decision due: TCGSelector {tcg_us:.1f} us, plain Selector {plain_us:.1f} us"
        f" -> {ratio:.2f}x")
    return {"tick_ratio": round(ratio, 3), "tick_tcg_us": round(tcg_us, 2),
            "tick_plain_us": round(plain_us, 2)}


def bench_sessions(log=print, quick=False) -> dict[str, Any]:
    """Whole tree plus simulated human on the simulated clock at 10 Hz, and the 42-session
    evaluation through the tree and through the event-driven replay."""
    from ..bt.loading import load_tree
    from ..bt.loop import run
    from ..bt.replay_tree import replay_tree
    from .run import simulated_human
    from ..clock import SimClock
    from ..replay import replay
    model = _shipped_model("object_naming")
    n = 20 if quick else 200

    def sessions():
        ended = 0
        for seed in range(n):
            clock = SimClock()
            result = run(load_tree("object_naming", model, clock, human=simulated_human("object_naming", "random"),
                                   seed=seed), clock,
                         hz=10.0)
            ended += result.status != "cut"
        return ended
    secs, ended = _median_time(sessions, 1 if quick else 3)
    assert ended == n, f"{n - ended} simulated sessions did not end"
    data = Path(__file__).parent.parent / "data" / "object_naming" / "validation"
    demos, _ = read_demonstrations([data], model.transitions)
    tree_s, tree_ok = _median_time(lambda: sum(replay_tree(model, d, hz=10.0).match for d in demos), 3)
    replay_s, rep = _median_time(lambda: replay(model, demos), 3)
    assert rep.reproduced == len(demos)
    log(f"  {n} random object-naming sessions through the tree at 10 Hz: {n / secs:.0f} sessions/s")
    log(f"  evaluation of {len(demos)} validation sessions: through the tree {tree_s:.3f} s "
        f"({tree_ok} reproduced), event-driven replay {replay_s:.3f} s")
    return {"sessions_per_s": round(n / secs, 1), "eval42_tree_s": round(tree_s, 3),
            "eval42_replay_s": round(replay_s, 4)}


def bench_ros(log=print, quick=False) -> dict[str, Any]:
    from .ros_bench import ros_latency
    return ros_latency(log=log, quick=quick)


def run(quick: bool = False, as_json: bool = False) -> dict[str, Any]:
    log = (lambda *a: print(*a, file=sys.stderr)) if as_json else print
    log(f"tcg-bt bench on {machine()}{' (quick)' if quick else ''}")
    result: dict[str, Any] = {"machine": machine(), "learn_s": None, "learn_vs_read": None,
                              "learn_peak_mib": None, "decision_p50_us": None, "decision_p99_us": None,
                              "decision_vs_tick": None, "decision_k64_vs_k1": None,
                              "learn_jobs_auto_vs_one": None, "learn_cli_vs_inprocess": None,
                              "learn_long_peak_vs_bytes": None,
                              "tick_ratio": None, "sessions_per_s": None,
                              "ros_latency_ms": None}
    parts = [("learning", lambda: bench_learning(QUICK_SIZES if quick else SIZES, log)),
             ("start-up", lambda: bench_startup(log, quick)),
             ("long demonstration", lambda: bench_long_demonstration(log, quick)),
             ("decisions", lambda: bench_decisions(log)),
             ("session length", lambda: bench_session_length(log, 5 if quick else 20)),
             ("ticks", lambda: bench_ticks(log, quick)),
             ("sessions", lambda: bench_sessions(log, quick)),
             ("ros", lambda: bench_ros(log, quick))]
    for name, fn in parts:
        try:
            result.update(fn())
        except (ImportError, OSError, RuntimeError) as exc:   # a part that cannot run here
            print(f"bench: {name} could not run: {exc}", file=sys.stderr)
    return result


def _learning_rows(r: dict[str, Any]) -> list[tuple[str, str, str]]:
    """`format_table`'s rows of learning's speed: by size, on worker processes."""
    rows = []
    ratios = r.get("learn_vs_read") or {}
    reads = r.get("read_s") or {}
    for n, s in (r.get("learn_s") or {}).items():
        vs = f" = {ratios[n]}x the read-only pass ({reads[n]:.3f} s)" if n in ratios and n in reads else ""
        if n in (r.get("parse_vs_read") or {}):
            vs += f", parsing alone {r['parse_vs_read'][n]}x"
        rows.append((f"learn {int(n):,} demonstrations", f"{s:.3f} s{vs}",
                     "target: <= 2x read-only, linear" if n == max(r["learn_s"], key=int) else ""))
    autos = r.get("learn_jobs_auto_vs_one") or {}
    if autos:
        workers = r.get("learn_jobs_auto_workers") or {}
        cpus = r.get("learn_jobs_auto_cpu_vs_one") or {}
        rows.append(("learn --jobs auto / one process", ", ".join(
            f"{int(n):,}: {v}x ({workers.get(n, '?')} proc.; CPU with the workers' "
            f"{cpus.get(n, 'n/a')}x)" for n, v in autos.items()), "target: <= 1.0x"))
    for n, s in (r.get("learn_jobs_s") or {}).items():
        cpu, one = (r.get("learn_jobs_cpu_s") or {}).get(n), (r.get("learn_one_cpu_s") or {}).get(n)
        rows.append((f"learn {int(n):,}, files read on {r.get('learn_jobs')} processes",
                     f"{s:.3f} s" + (f", CPU {cpu} s with the workers' (one process {one} s)"
                                     if cpu is not None else ""), "same model as one process"))
    return rows


def format_table(r: dict[str, Any]) -> str:
    """Each figure beside its ratio to the yardstick measured in the same run."""
    def fmt(v, unit=""):
        return "n/a" if v is None else f"{v}{unit}"
    rows = [("machine", r["machine"], ""), *_learning_rows(r)]
    if r.get("startup_learn_s") is not None:
        rows.append((f"tcg-bt learn {r['startup_size']:,} / (in-process + bare python)",
                     f"{r['learn_cli_vs_inprocess']}x ({r['startup_learn_s']:.3f} s; "
                     f"{r['startup_in_process_s']:.3f} + {r['startup_bare_s']:.3f} s; against a "
                     f"process's first learning {r['learn_cli_vs_first_inprocess']}x; in CPU "
                     f"{r['learn_cli_cpu_vs_inprocess']}x)", "target: <= 1.5x"))
        rows.append(("tcg-bt --help / show (bare python)", f"{r['startup_help_s']:.3f} / "
                     f"{r['startup_show_s']:.3f} s ({r['startup_bare_s']:.3f} s)", ""))
        rows.append(("imports of tcg-bt learn (self ms)", f"{r['import_total_ms']} ms: " + ", ".join(
            f"{m} {ms}" for m, ms, _ in (r.get("import_top") or [])[:6]), "python -X importtime"))
    if r.get("learn_long_peak_vs_bytes") is not None:
        rows.append(("learn one long demonstration, peak / its bytes",
                     f"{r['learn_long_peak_vs_bytes']}x ({r['learn_long_peak_mib']} MiB for "
                     f"{r['learn_long_bytes']:,} bytes; {r['learn_long_cpu_s']} s CPU)",
                     "target: <= 4x + fixed"))
    peaks = r.get("learn_peak_mib_per_size") or {}
    lists = r.get("learn_list_peak_mib_per_size") or {}
    floors = r.get("read_stream_peak_mib_per_size") or {}
    counted = r.get("count_fit_stream_peak_mib_per_size") or {}
    targets = {"10000": "target: <= 40 MiB", "100000": "target: <= 150 MiB"}
    for n, mib in peaks.items():
        rows.append((f"learn peak memory, {int(n):,}", f"{mib} MiB (whole list {fmt(lists.get(n))}, "
                     f"streamed into count+fit {fmt(counted.get(n))}, reading alone {fmt(floors.get(n))})",
                     targets.get(n, "")))
    if not peaks:
        rows.append(("learn peak memory", fmt(r.get("learn_peak_mib"), " MiB"), ""))
    rows += [("model file size", ", ".join(f"{int(k):,}: {v} B" for k, v in
                                          (r.get("model_bytes") or {}).items()) or "n/a",
              "flat once contexts are seen"),
             ("decision latency p50 / p99", f"{fmt(r.get('decision_p50_us'))} / "
                                            f"{fmt(r.get('decision_p99_us'), ' us')}", "target: p99 < 50 us"),
             ("decision / plain Selector tick (p50; p99)",
              f"{fmt(r.get('decision_vs_tick'), 'x')}; {fmt(r.get('decision_p99_vs_tick'), 'x')} "
              f"(tick {fmt(r.get('plain_tick_p50_us'))} / {fmt(r.get('plain_tick_p99_us'), ' us')})",
              "target: <= 1.2x, p99 <= 1.5x"),
             ("decision by actions before it, k: / plain tick",
              ", ".join(f"{k}: {v}x" for k, v in (r.get("decision_by_k_vs_tick") or {}).items()) or "n/a",
              "perception on, weak fragments"),
             ("decision at k=64 / at k=1", fmt(r.get("decision_k64_vs_k1"), "x"), "target: <= 1.1x"),
             ("TCGSelector tick / plain Selector", fmt(r.get("tick_ratio"), "x"), "target: <= 1.2x"),
             ("simulated sessions per second", fmt(r.get("sessions_per_s")), "target: >= 50"),
             ("evaluation of 42 sessions (tree / replay)", f"{fmt(r.get('eval42_tree_s'))} / "
                                                          f"{fmt(r.get('eval42_replay_s'), ' s')}", "target: < 1 s"),
             ("ROS deadline -> action message", fmt(r.get("ros_latency_ms"), " ms"), "target: < 5 ms median")]
    w = max(len(a) for a, _, _ in rows)
    v = max(len(str(b)) for _, b, _ in rows)
    return "\n".join(f"{a:<{w}}  {str(b):<{v}}  {c}".rstrip() for a, b, c in rows)
