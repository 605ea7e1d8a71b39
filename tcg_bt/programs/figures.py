"""Figures in the docs come from the programs that measure them, never typed by hand.

A page marks a generated block with the renderer and the JSON file it is made from (a
program's `--json` output, committed under `docs/data/`):

    <!-- figures: generated data/generated.json -->
    ... the table, written by this module ...
    <!-- /figures -->

`python -m tcg_bt.programs.figures docs` rewrites every block from its JSON after re-running
the program:

    tcg-bt experiments --json > docs/data/experiments.json     # experiments, recoverable
    tcg-bt experiments --generated 200 --json > docs/data/generated.json
    tcg-bt bench --json > docs/data/bench.json                 # bench

`stale(docs)` lists the blocks that do not match, and the docs test fails on any.
"""
from __future__ import annotations

import json
import re
import sys
from pathlib import Path
from typing import Callable

BLOCK = re.compile(r"(<!-- figures: (\S+) (\S+) -->\n)(.*?)(<!-- /figures -->)", re.S)


def generated_table(data: dict) -> str:
    """`tcg-bt experiments --generated N --json` as the docs' table and its two checks."""
    lines = ["| demonstrations | tasks | held-out | learnable | reproduced | of learnable "
             "| decisions the graph forbids | decided during a waited-for response "
             "| perception on ≠ off | live sessions right |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in data["rows"]:
        size = "all (80)" if r["size"] == "all" else r["size"]
        lines.append(f"| {size} | {r['tasks']} | {r['heldout']} | {r['learnable']} | "
                     f"{r['reproduced']} | **{100 * r['reproduced'] / max(r['learnable'], 1):.1f} %** | {r['forbidden']} | "
                     f"{r['during_response']} | {r['perception_differs']} | "
                     f"{r['live_correct']} / {r['live']} |")
    ren, ticks = data["renaming"], data["tick_rates"]
    lines.append("")
    lines.append(f"Renaming every label: {ren['differ']} of {ren['sessions']} sessions differ; "
                 f"trees ticked at 10 Hz and 100 Hz: {ticks['differ']} of {ticks['sessions']} "
                 "differ.")
    return "\n".join(lines) + "\n"


def _n(v) -> str:
    return f"{int(v):,}"


def _each(d: dict, fmt: str = "{}") -> str:
    return " / ".join(fmt.format(v) for v in d.values())


def _sizes(d: dict) -> str:
    return " / ".join(_n(k) for k in d)


def bench_table(r: dict) -> str:
    """`tcg-bt bench --json` as the docs' table: each figure beside its ratio to its yardstick.
    A part that could not run on the machine (its keys absent or null) shows as n/a."""
    def get(key, fmt="{}"):
        v = r.get(key)
        return "n/a" if v is None else fmt.format(v)
    learn, read = r.get("learn_s") or {}, r.get("read_s") or {}
    vs, parse = r.get("learn_vs_read") or {}, r.get("parse_vs_read") or {}
    big = [n for n in learn if int(n) >= 10000]
    ratio = " / ".join(f"**{vs[n]}**" if n in big else str(vs[n]) for n in learn if n in vs)
    peaks, lists = r.get("learn_peak_mib_per_size") or {}, r.get("learn_list_peak_mib_per_size") or {}
    streams = r.get("read_stream_peak_mib_per_size") or {}
    by_k, by_k_vs = r.get("decision_by_k_us") or {}, r.get("decision_by_k_vs_tick") or {}
    rows = [
        f"| learn, reading the text files included: {_sizes(learn)} object-naming demonstrations "
        f"| {_each(learn, '{:.3f}')} s | {ratio} × the read-only pass ({_each(read, '{:.3f}')} s) "
        f"| ≤ 2× at {' and '.join(_n(n) for n in big) or 'the largest'}, linear |",
        f"| of which parsing (the stream alone) | | {_each(parse)} × the read-only pass | |",
    ]
    for n, s in (r.get("learn_jobs_s") or {}).items():
        rows.append(f"| learn {_n(n)} with the files parsed on {r.get('learn_jobs')} processes "
                    f"(`--jobs {r.get('learn_jobs')}`) | {s:.3f} s | | the same model |")
    auto, auto_cpu = r.get("learn_jobs_auto_vs_one") or {}, r.get("learn_jobs_auto_cpu_vs_one") or {}
    workers = r.get("learn_jobs_auto_workers") or {}
    if auto:
        rows.append(f"| learn with `--jobs auto` ({_each(workers)} process(es) at {_sizes(auto)}) "
                    f"| | {_each(auto)} × one process (CPU, its workers' included: "
                    f"{_each(auto_cpu)} ×) | ≤ 1.0 |")
    rows.append(f"| `tcg-bt learn` of {get('startup_size', '{:,}')} demonstrations, the whole "
                f"command | {get('startup_learn_s')} s | **{get('learn_cli_vs_inprocess')}×** "
                f"(in-process learning {get('startup_in_process_s')} s + a bare interpreter "
                f"{get('startup_bare_s')} s); `--help` {get('startup_help_s')} s, `show` "
                f"{get('startup_show_s')} s | ≤ 1.5× |")
    rows.append(f"| learning one long demonstration ({get('learn_long_bytes', '{:,}')} bytes), "
                f"peak memory (tracemalloc, reading included) | {get('learn_long_peak_mib')} MiB, "
                f"{get('learn_long_cpu_s')} s CPU | **{get('learn_long_peak_vs_bytes')}×** its "
                f"bytes | ≤ 4× + a fixed part |")
    targets = {"10000": "≤ 40", "100000": "≤ 150"}
    rows += [
        f"| peak memory (tracemalloc) of reading + learning, {_sizes(peaks)} | {_each(peaks)} MiB | "
        f"| {' / '.join(targets.get(n, '') for n in peaks)} MiB |",
        f"| … the same from the whole list (`read_demonstrations`) | {_each(lists)} MiB | | |",
        f"| … reading alone, streamed | {_each(streams)} MiB | | |",
        f"| model file size at {_sizes(r.get('model_bytes') or {})} "
        f"| {_each(r.get('model_bytes') or {}, '{:,}')} bytes | | flat once the contexts are seen |",
        f"| decision latency of `PolicySelector.step` over 20 replays of the validation set, "
        f"p50 / p99 | {get('decision_p50_us')} / {get('decision_p99_us')} µs "
        f"| **{get('decision_vs_tick')}×** / {get('decision_p99_vs_tick')}× a plain Selector tick "
        f"({get('plain_tick_p50_us')} / {get('plain_tick_p99_us')} µs) | ≤ 1.2×, p99 ≤ 1.5× |",
        f"| decision by actions before it, k = {' / '.join(by_k)} (perception on, weak fragments) "
        f"| {_each(by_k)} µs | {_each(by_k_vs)} × a plain tick "
        f"({get('decision_by_k_tick_p50_us')} µs); k=64 / k=1 **{get('decision_k64_vs_k1')}** "
        f"| k=64 / k=1 ≤ 1.1 |",
        f"| tick of a TCGSelector with no decision due | {get('tick_tcg_us')} µs "
        f"| {get('tick_ratio')}× a plain Selector tick ({get('tick_plain_us')} µs) | ≤ 1.2× |",
        f"| random object-naming sessions, whole tree + simulated participant, 10 Hz simulated "
        f"clock | {get('sessions_per_s')} sessions/s | | ≥ 50 |",
        f"| evaluation of the 42 validation sessions, through the tree at 10 Hz / event-driven "
        f"replay | {get('eval42_tree_s')} / {get('eval42_replay_s')} s | | < 1 s |",
        f"| ROS node: TCG deadline → `~/action` arriving in another process "
        f"({get('ros_latency_samples')} decisions) | median {get('ros_latency_ms', '{:.1f}')} ms, "
        f"p90 {get('ros_latency_p90_ms', '{:.1f}')} ms | | median < 5 ms |",
    ]
    head = ["| what | figure | ratio to its yardstick | target |", "|---|---|---|---|"]
    return f"On {r.get('machine', 'n/a')}{' (quick mode)' if r.get('quick') else ''}:\n\n" + \
        "\n".join(head + rows) + "\n"


def experiments_table(data: dict) -> str:
    """`tcg-bt experiments --json` as the program prints its table (its own formatter)."""
    from dataclasses import fields
    from .experiments import Row, format_table
    names = {f.name for f in fields(Row)}
    rows = [Row(**{k: v for k, v in d.items() if k in names}) for d in data["rows"]]
    return "```\n" + format_table(rows) + "\n```\n"


TASK_NAMES = {"object_naming": "object naming", "packaging": "packaging", "handover": "handover"}


def recoverable_table(data: dict) -> str:
    """The TCG's share of the recoverable noisy validation sessions of `tcg-bt experiments
    --json` (its `of_recoverable`), a row per task and a column per noise level."""
    rows = [r for r in data["rows"] if r["model"] == "tcg" and r["set"] == "validation"
            and not r.get("kind") and r["noise"] > 0 and r["task"] in TASK_NAMES]
    levels = sorted({r["noise"] for r in rows})
    cell = {(r["task"], r["noise"]): r for r in rows}
    lines = ["| | " + " | ".join(f"{100 * n:g} %" for n in levels) + " |",
             "|---|" + "---|" * len(levels)]
    for task, name in TASK_NAMES.items():
        if any((task, n) in cell for n in levels):
            lines.append(f"| {name}, with the perception model | " + " | ".join(
                f"**{100 * cell[task, n]['of_recoverable']:.1f} %**" if (task, n) in cell else "-"
                for n in levels) + " |")
    return "\n".join(lines) + "\n"


RENDERERS: dict[str, Callable[[dict], str]] = {"generated": generated_table, "bench": bench_table,
                                               "experiments": experiments_table,
                                               "recoverable": recoverable_table}


def _render(page: Path, renderer: str, source: str) -> str:
    if renderer not in RENDERERS:
        raise ValueError(f"{page}: unknown figures renderer {renderer!r} "
                         f"(known: {', '.join(sorted(RENDERERS))})")
    path = page.parent / source
    if not path.is_file():
        raise ValueError(f"{page}: figures source {source} not found (commit the program's --json "
                         f"output there)")
    data = json.loads(path.read_text(encoding="utf-8"))
    return RENDERERS[renderer](data)


def _pages(docs: Path):
    return sorted(p for p in Path(docs).rglob("*.md"))


def stale(docs: Path) -> list[str]:
    """`page: renderer source` of every generated block that differs from its JSON."""
    out = []
    for page in _pages(docs):
        for m in BLOCK.finditer(page.read_text(encoding="utf-8")):
            if m.group(4) != _render(page, m.group(2), m.group(3)):
                out.append(f"{page}: {m.group(2)} {m.group(3)}")
    return out


def update(docs: Path) -> list[Path]:
    """Rewrite every generated block from its JSON; the pages that changed."""
    changed = []
    for page in _pages(docs):
        text = page.read_text(encoding="utf-8")
        new = BLOCK.sub(lambda m: m.group(1) + _render(page, m.group(2), m.group(3)) + m.group(5),
                        text)
        if new != text:
            page.write_text(new, encoding="utf-8")
            changed.append(page)
    return changed


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    docs = Path(args[0] if args else "docs")
    for page in update(docs):
        print(f"updated {page}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
