"""Learning curve: how many demonstrations a user needs, measured on sessions that can be learned.

A user teaching the robot their own task has few demonstrations. The curve learns
each model (the TCG and the baselines of `tcg_bt.programs.experiments`) from N
demonstrations drawn at random from a training pool (N = 3, 5, 10, 20, 40 and
all; 10 draws each, seeded) and replays a fixed set of held-out sessions
closed-loop (`tcg_bt.replay.replay_one`). Both sets come from the ``varied``
population of `sim_humans` (a personality per session), on all three tasks.

A session the draw never showed the way to cannot be asked of any learner, so
the rate that counts is among the *learnable* held-out sessions (`learnable`):
every step the session takes -- (robot action, trigger or ``TIMEOUT``, next action
or ``END``), read from the demonstration exactly as learning reads it
(`tcg_bt.context.recorded_steps`) --
occurs in the draw after that action or after another member of its role group
(the actions that are alternatives at one decision: the destinations of one
origin share a group, transitively, as in learning). The session's first action
must be a first action in the draw, too. Timing is not part of it: a learnable
session can still fail because the model waits too long or too short.
"""
from __future__ import annotations

import random
import time
import warnings
from dataclasses import asdict, dataclass, field
from typing import Callable, Iterable, Sequence

from ..context import END, recorded_steps
from ..demonstrations import Demonstration
from ..errors import InputError, TCGError
from .plotting import PLOT_STYLE, panels, save_png

START = "START"
TASKS = ("object_naming", "packaging", "handover")   # sim_humans.TASKS, in the table's order
SIZES = (3, 5, 10, 20, 40, 0)      # 0: all of the pool
Step = tuple[str, str, str]         # (robot action, trigger or TIMEOUT, next action or END)


# --- learnability ---------------------------------------------------------------------------

def steps(demo: Demonstration, tol: float = 0.05) -> list[Step]:
    """The decisions of `demo` as learning reads them (`tcg_bt.context.recorded_steps`):
    (action, trigger, next), the first one being (START, "", first action)."""
    robot = [a for a in demo.actions if not a.transition]
    obs = [a for a in demo.actions if a.transition]
    if not robot:
        return []
    out: list[Step] = [(START, "", robot[0].label)]
    for st in recorded_steps(robot, obs, tol):
        out.append((st.action.label, st.T, st.next.label if st.next is not None else END))
    return out


def role_groups(demos: Iterable[Demonstration], tol: float = 0.05) -> dict[str, frozenset[str]]:
    """Action -> its role group in `demos`, as learning groups them
    (`tcg_bt.learning.structure.role_groups`): the destinations of one origin share a
    group, transitively; an action that is never a destination is a group of its own."""
    from ..learning.structure import role_groups as groups_of
    labels: set[str] = set()
    edges = set()
    for d in demos:
        for label, t, nxt in steps(d, tol):
            if label != START:
                labels.add(label)
            if label != START and nxt != END:
                edges.add((label, nxt, t))
                labels.add(nxt)
    members, _ = groups_of(sorted(labels), sorted(edges))
    return {x: frozenset(group) for group in members for x in group}


class Learnability:
    """What a training draw shows: its steps per role group; `learnable(session)`."""

    def __init__(self, train: Sequence[Demonstration], tol: float = 0.05):
        self.tol = tol
        self.groups = role_groups(train, tol)
        self.seen: set[tuple[frozenset[str], str, str]] = set()
        for d in train:
            for label, t, nxt in steps(d, tol):
                self.seen.add((self._group(label), t, nxt))

    def _group(self, label: str) -> frozenset[str]:
        return frozenset((START,)) if label == START else self.groups.get(label, frozenset((label,)))

    def missing(self, demo: Demonstration) -> list[Step]:
        """The steps of `demo` that the draw never took (after the action or its group)."""
        return [s for s in steps(demo, self.tol) if (self._group(s[0]), s[1], s[2]) not in self.seen]

    def learnable(self, demo: Demonstration) -> bool:
        return not self.missing(demo)


def learnable(session: Demonstration, train: Sequence[Demonstration], tol: float = 0.05) -> bool:
    """Whether every step of `session` occurs in `train` after its action or a member of the
    action's role group (see the module docstring)."""
    return Learnability(train, tol).learnable(session)


# --- the curve ------------------------------------------------------------------------------

@dataclass(frozen=True)
class CurveConfig:
    """Sizes and seeds of one curve; `quick()` is the small version for CI."""

    seed: int = 1
    sizes: tuple[int, ...] = SIZES
    draws: int = 10
    pool: int = 100          # training pool per task ("all" learns from the whole pool)
    heldout: int = 50        # held-out sessions per task
    tasks: tuple[str, ...] = TASKS
    models: tuple[str, ...] = ("tcg", "point", "fsm")
    population: str = "varied"
    generated: int = 10      # generated tasks (sim_humans.random_tasks, seeds 0..), one row set

    @classmethod
    def quick(cls, seed: int = 1) -> "CurveConfig":
        return cls(seed=seed, sizes=(3, 10, 0), draws=2, pool=20, heldout=10, generated=2)


@dataclass
class CurveRow:
    task: str
    model: str
    train_size: int
    size: str                 # "3", ..., "all"
    draw: int
    heldout: int
    learnable: int
    reproduced: int           # among all held-out sessions
    reproduced_learnable: int
    error: str = ""
    warnings: int = 0         # warnings raised while learning this draw (shown nowhere else)
    failures: list[dict] = field(default_factory=list)   # learnable sessions not reproduced

    def to_dict(self) -> dict:
        return asdict(self)


def curve_data(config: CurveConfig) -> dict[str, tuple[list[Demonstration], list[Demonstration]]]:
    """task -> (training pool, held-out sessions), from the configured population."""
    from sim_humans import generate
    out = {}
    for i, task in enumerate(config.tasks):
        seed = config.seed * 1000 + 500 + 10 * i
        pool = generate(task, config.pool, seed, population=config.population)
        held = generate(task, config.heldout, seed + 1, population=config.population)
        for k, d in enumerate(held):
            d.name = f"{task}_heldout_{k:03d}"
        out[task] = (pool, held)
    return out


def draws_of(config: CurveConfig, task: str, pool: Sequence[Demonstration]
             ) -> list[tuple[int, str, int, list[Demonstration]]]:
    """(train_size, size label, draw, demonstrations) of every draw; "all" is drawn once."""
    out = []
    for size in config.sizes:
        if size == 0 or size >= len(pool):
            if any(lab == "all" for _, lab, _, _ in out):
                continue
            out.append((len(pool), "all", 0, list(pool)))
            continue
        for k in range(config.draws):
            rng = random.Random(f"{config.seed}:{task}:{size}:{k}")
            out.append((size, str(size), k, rng.sample(list(pool), size)))
    return out


GENERATED = "generated"     # the row set of the generated tasks (one task name for all)


def generated_data(config: CurveConfig) -> list[tuple[object, list, list]]:
    """(task, training pool, held-out sessions) of each generated task, as `Recorded`s: a
    generated task says itself which held-out sessions a draw can teach
    (`random_tasks.learnable`: rule branches, relations, the counts that pin a threshold)."""
    from sim_humans import random_tasks as rt
    out = []
    for k in range(config.generated):
        task = rt.draw_task(k)
        out.append((task, rt.generate(task, config.pool, config.seed),
                    rt.heldout(task, config.heldout, config.seed + 1)))
    return out


def run_curve(config: CurveConfig = CurveConfig(),
              progress: Callable[[int, int, str], None] | None = None) -> list[CurveRow]:
    """Every row of the curve: one per (task, size, draw, model); the generated tasks' rows
    are named `GENERATED` and summed over the tasks."""
    from sim_humans import TRANSITIONS
    from sim_humans import random_tasks as rt
    data = curve_data(config)
    jobs = []
    for task in config.tasks:
        pool, held = data[task]
        for train_size, label, draw, train in draws_of(config, task, pool):
            judge = Learnability(train)
            jobs.append((task, TRANSITIONS[task], train_size, label, draw, train, held,
                         [judge.learnable(d) for d in held]))
    for gtask, pool, held in generated_data(config):
        for train_size, label, draw, train in draws_of(config, gtask.name, pool):
            jobs.append((GENERATED, gtask.transitions, train_size, label, draw,
                         [r.demo for r in train], [r.demo for r in held], rt.learnable(train, held)))
    rows: list[CurveRow] = []
    for n, job in enumerate(jobs):
        if progress:
            progress(n, len(jobs), f"{job[0]} size {job[3]} draw {job[4]}")
        rows.extend(_curve_rows(config, *job))
    if progress:
        progress(len(jobs), len(jobs), "done")
    return rows


def _curve_rows(config: CurveConfig, task: str, transitions, train_size: int, label: str,
                draw: int, train: list, held: list, ok: list[bool]) -> list[CurveRow]:
    """One draw's rows: each model learned from `train`, every held-out session replayed."""
    from .experiments import MODEL_OPTIONS
    from ..learning import learn
    from ..replay import replay_one
    rows = []
    for model_name in config.models:
        row = CurveRow(task, model_name, train_size, label, draw, len(held), sum(ok), 0, 0)
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                model = learn(train, transitions, **MODEL_OPTIONS[model_name])
            row.warnings = len(caught)
        except (TCGError, InputError, ValueError) as exc:
            row.error = str(exc)
            rows.append(row)
            continue
        for demo, is_learnable in zip(held, ok):
            r = replay_one(model, demo)
            row.reproduced += r.match
            row.reproduced_learnable += r.match and is_learnable
            if is_learnable and not r.match:
                row.failures.append({"name": r.name, "reason": r.reason})
        rows.append(row)
    return rows


def summarize(rows: Sequence[CurveRow]) -> list[dict]:
    """Per (task, model, size): totals over the draws, the rate among learnable sessions,
    how many draws reproduced all their learnable sessions, and the worst draw."""
    groups: dict[tuple[str, str, str], list[CurveRow]] = {}
    for r in rows:
        groups.setdefault((r.task, r.model, r.size), []).append(r)
    out = []
    for (task, model, size), rs in groups.items():
        held = sum(r.heldout for r in rs)
        ok = sum(r.learnable for r in rs)
        rep = sum(r.reproduced_learnable for r in rs)
        per_draw = [r.reproduced_learnable / r.learnable for r in rs if r.learnable]
        out.append({"task": task, "model": model, "size": size, "train_size": rs[0].train_size,
                    "draws": len(rs), "heldout": held, "learnable": ok,
                    "learnable_rate": ok / held if held else 0.0,
                    "reproduced": sum(r.reproduced for r in rs),
                    "reproduced_learnable": rep, "rate": rep / ok if ok else 0.0,
                    "perfect_draws": sum(r.reproduced_learnable == r.learnable for r in rs),
                    "worst_draw": min(per_draw) if per_draw else 0.0,
                    "errors": sum(bool(r.error) for r in rs)})
    return out


def to_json(rows: Sequence[CurveRow], config: CurveConfig) -> dict:
    return {"config": asdict(config), "rows": [r.to_dict() for r in rows],
            "summary": summarize(rows)}


SUMMARY_COLUMNS = ("task", "model", "size", "draws", "heldout", "learnable", "reproduced",
                   "rate", "perfect", "worst")


def format_summary(summary: Sequence[dict]) -> str:
    """The curve as a table: reproduced among learnable held-out sessions, per size."""
    cells = [list(SUMMARY_COLUMNS)]
    for s in summary:
        cells.append([s["task"], s["model"], s["size"], str(s["draws"]), str(s["heldout"]),
                      f"{s['learnable']} ({100 * s['learnable_rate']:.0f}%)",
                      f"{s['reproduced_learnable']}/{s['learnable']}", f"{100 * s['rate']:.1f}%",
                      f"{s['perfect_draws']}/{s['draws']}", f"{100 * s['worst_draw']:.0f}%"])
    widths = [max(len(line[i]) for line in cells) for i in range(len(SUMMARY_COLUMNS))]
    left = {"task", "model"}

    def fmt(line):
        return "  ".join(v.ljust(w) if c in left else v.rjust(w)
                         for v, w, c in zip(line, widths, SUMMARY_COLUMNS)).rstrip()
    return "\n".join([fmt(cells[0]), fmt(["-" * w for w in widths])] + [fmt(c) for c in cells[1:]])


def plot_curve(summary: Sequence[dict], path) -> None:
    """Reproduced among learnable held-out sessions vs training size, one panel per task (PNG)."""
    tasks = list(dict.fromkeys(s["task"] for s in summary))
    plt, fig, axes = panels(len(tasks))
    for ax, task in zip(axes, tasks):
        rows = [s for s in summary if s["task"] == task]
        sizes = list(dict.fromkeys(s["size"] for s in rows))
        xs = range(len(sizes))
        for model in dict.fromkeys(s["model"] for s in rows):
            by = {s["size"]: s for s in rows if s["model"] == model}
            ax.plot(list(xs), [100 * by[z]["rate"] for z in sizes], label=model,
                    **PLOT_STYLE.get(model, {}))
        first = {s["size"]: s for s in rows}
        ax.plot(list(xs), [100 * first[z]["learnable_rate"] for z in sizes], color="grey",
                linestyle="-.", linewidth=1.0, label="learnable")
        ax.set_xticks(list(xs))
        ax.set_xticklabels([f"{z}\n({first[z]['train_size']})" if z == "all" else z for z in sizes])
        ax.set_title("generated tasks" if task == GENERATED else f"{task} (varied population)")
        ax.set_xlabel("demonstrations")
        ax.set_ylabel("learnable held-out reproduced (%)")
        ax.set_ylim(-5, 105)
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right")
    save_png(plt, fig, path)


def terminal_progress(stream=None) -> Callable[[int, int, str], None]:
    import sys
    stream = stream or sys.stderr
    t0 = time.perf_counter()

    def show(done: int, total: int, what: str) -> None:
        end = "\n" if done == total else ""
        stream.write(f"\rcurve: {done}/{total} draws  {time.perf_counter() - t0:5.1f} s  {what}"
                     .ljust(78) + end)
        stream.flush()
    return show
