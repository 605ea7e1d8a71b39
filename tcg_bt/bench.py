"""Benchmarks that print figures (`tcg-bt bench`); they never fail on a time.

`--quick` runs small sizes for CI and checks that every result is right (models
learned, decisions taken, sessions ending), never how fast it was.
"""
from __future__ import annotations

import gc
import json
import os
import platform
import statistics
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path
from typing import Any, Callable

from .demonstrations import read_demonstrations
from .learning import learn
from .model import dumps

SIZES = (123, 1_000, 10_000, 100_000)
QUICK_SIZES = (123, 1_000)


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


def bench_learning(sizes=SIZES, log=print) -> dict[str, Any]:
    """Seconds to read text demonstration files and learn, peak memory, model size."""
    from sim_humans.operator import TRANSITIONS, generate, write_set
    trans = TRANSITIONS["object_naming"]
    seconds, model_bytes, peak = {}, {}, 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            folder = Path(tmp) / str(n)
            write_set(generate("object_naming", n, seed=7), folder, fmt="text", transitions=trans)

            def run():
                demos, t = read_demonstrations([folder], trans)
                return learn(demos, t)
            repeats = 3 if n <= 10_000 else 1
            secs, model = _median_time(run, repeats)
            seconds[str(n)] = round(secs, 4)
            model_bytes[str(n)] = len(dumps(model).encode())
            if n == sizes[-1] or n <= 10_000:
                tracemalloc.start()
                run()
                peak = max(peak, tracemalloc.get_traced_memory()[1] / 2**20)
                tracemalloc.stop()
            log(f"  learn {n:>7} demonstrations: {secs:7.3f} s, model {model_bytes[str(n)]} bytes")
            assert model.summary["demonstrations"] == n
    return {"learn_s": seconds, "learn_peak_mib": round(peak, 1), "model_bytes": model_bytes}


def bench_decisions(log=print) -> dict[str, Any]:
    """Latency of `PolicySelector.step` when it decides, over a replay of the validation set."""
    from .model import load
    from .policy import PolicySelector
    from .replay import replay_one
    from .demonstrations import read_demonstrations as read
    data = Path(__file__).parent / "data" / "object_naming"
    model = learn(*read([data / "train"], ("CORRECT", "INCORRECT")))
    demos, _ = read([data / "validation"], model.transitions)

    class Timed(PolicySelector):
        samples: list[int] = []

        def step(self, t):
            t0 = time.perf_counter_ns()
            d = super().step(t)
            if d is not None:
                Timed.samples.append(time.perf_counter_ns() - t0)
            return d
    reproduced = 0
    for _ in range(20):
        for demo in demos:
            reproduced += replay_one(model, demo, selector=Timed(model)).match
    s = sorted(Timed.samples)
    p50, p99 = s[len(s) // 2] / 1e3, s[int(len(s) * 0.99)] / 1e3
    log(f"  decision latency over {len(s)} decisions: p50 {p50:.1f} us, p99 {p99:.1f} us")
    assert reproduced == 20 * len(demos), "replay of the validation set must reproduce every session"
    return {"decision_p50_us": round(p50, 2), "decision_p99_us": round(p99, 2), "decisions_timed": len(s)}


def bench_ticks(log=print, quick=False) -> dict[str, Any]:
    from .bt.bench import tick_ratio
    return tick_ratio(log=log, quick=quick)


def bench_sessions(log=print, quick=False) -> dict[str, Any]:
    from .bt.bench import sessions_per_second
    return sessions_per_second(log=log, quick=quick)


def bench_ros(log=print, quick=False) -> dict[str, Any]:
    from .ros.bench import ros_latency
    return ros_latency(log=log, quick=quick)


def run(quick: bool = False, as_json: bool = False) -> dict[str, Any]:
    log = (lambda *a: print(*a, file=sys.stderr)) if as_json else print
    log(f"tcg-bt bench on {machine()}{' (quick)' if quick else ''}")
    result: dict[str, Any] = {"machine": machine(), "learn_s": None, "learn_peak_mib": None,
                              "decision_p50_us": None, "decision_p99_us": None,
                              "tick_ratio": None, "sessions_per_s": None, "ros_latency_ms": None}
    parts = [("learning", lambda: bench_learning(QUICK_SIZES if quick else SIZES, log)),
             ("decisions", lambda: bench_decisions(log)),
             ("ticks", lambda: bench_ticks(log, quick)),
             ("sessions", lambda: bench_sessions(log, quick)),
             ("ros", lambda: bench_ros(log, quick))]
    for name, fn in parts:
        try:
            result.update(fn())
        except (ImportError, OSError, RuntimeError) as exc:   # a part that cannot run here
            print(f"bench: {name} could not run: {exc}", file=sys.stderr)
    return result


def format_table(r: dict[str, Any]) -> str:
    def fmt(v, unit=""):
        return "n/a" if v is None else f"{v}{unit}"
    rows = [("machine", r["machine"], "")]
    for n, s in (r.get("learn_s") or {}).items():
        rows.append((f"learn {int(n):,} demonstrations", f"{s:.3f} s",
                     "target: linear, 100,000 in < 10 s" if n == "100000" else ""))
    rows += [("learn peak memory", fmt(r.get("learn_peak_mib"), " MiB"), ""),
             ("model file size", ", ".join(f"{int(k):,}: {v} B" for k, v in
                                          (r.get("model_bytes") or {}).items()) or "n/a",
              "flat once contexts are seen"),
             ("decision latency p50 / p99", f"{fmt(r.get('decision_p50_us'))} / "
                                            f"{fmt(r.get('decision_p99_us'), ' us')}", "target: p99 < 50 us"),
             ("TCGSelector tick / plain Selector", fmt(r.get("tick_ratio"), "x"), "target: <= 1.2x"),
             ("simulated sessions per second", fmt(r.get("sessions_per_s")), "target: >= 50"),
             ("ROS deadline -> action message", fmt(r.get("ros_latency_ms"), " ms"), "target: < 5 ms median")]
    w = max(len(a) for a, _, _ in rows)
    v = max(len(str(b)) for _, b, _ in rows)
    return "\n".join(f"{a:<{w}}  {str(b):<{v}}  {c}".rstrip() for a, b, c in rows)
