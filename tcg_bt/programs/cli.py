"""The `tcg-bt` command line. Bad input exits with status 2 and writes nothing."""
from __future__ import annotations

import sys

try:
    # what every command needs, and nothing more: each command imports its own modules
    # when it runs (the package imports its names on first use), where main() takes a Ctrl-C
    import argparse
    import os
    from pathlib import Path
    from typing import Sequence

    from ..errors import InputError, TCGError
except KeyboardInterrupt:       # before main() can take it: as main() ends one
    print("tcg-bt: interrupted", file=sys.stderr)
    raise SystemExit(130) from None

# `sim_humans.population.POPULATIONS`, named here so that building the parser does not
# import the simulator (tests/programs/test_cli.py checks that the two agree)
POPULATIONS = ("default", "varied")

DATA = Path(__file__).parent / "data"


def _transitions(value: str | None) -> list[str]:
    return [t.strip() for t in value.split(",") if t.strip()] if value else []


def _jobs(value: str) -> int | str:
    """`--jobs N` or `--jobs auto` (`tcg_bt.demonstrations.parallel.auto_jobs`); a number
    below 1 is refused by `ParallelStream`, with the other bad values, as exit 2."""
    if value == "auto":
        return value
    try:
        return int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number or auto, got {value!r} (--jobs "
                                         f"alone goes after the demonstrations)") from None


def _check_output(path: str, flag: str, what: str = "file") -> None:
    """An output path must be in an existing, writable folder and not be a folder itself
    (nor empty, a name the file system refuses, a link or a special file: what
    `tcg_bt.files.atomic_write` would refuse at the end is refused before the work)."""
    import os
    import stat
    if not path:
        raise InputError("an empty file name", field=flag)
    folder = os.path.dirname(os.path.abspath(path))
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        st = None
    except OSError as exc:      # a name too long, under a file, a loop of links
        raise InputError(f"cannot write {what}: {exc.strerror or exc}", path, field=flag) from None
    if os.path.isdir(path):
        raise InputError("is a folder, expected a file name", path, field=flag)
    if st is not None and not stat.S_ISREG(st.st_mode):
        from ..files import file_kind
        kind = "a symbolic link" if stat.S_ISLNK(st.st_mode) else file_kind(st.st_mode)
        raise InputError(f"cannot write {what}: it is {kind}; refusing to replace it", path,
                         field=flag)
    if not os.path.isdir(folder):
        raise InputError("the folder does not exist", path, field=flag)
    if not os.access(folder, os.W_OK):
        raise InputError("the folder is not writable", path, field=flag)


def _cmd_learn(args) -> int:
    """`learn`; with `--update M -o OUT`, one writer of OUT at a time (an advisory lock beside
    it, `tcg_bt.files.exclusive_lock`): a second update waits, then reads what the first wrote,
    so no demonstration is lost."""
    for flag, value in (("-o", args.output), ("--update", args.update)):
        if value is not None and not value:
            raise InputError("an empty file name", field=flag)
    if not (args.update and args.output):
        return _learn(args)
    from ..files import exclusive_lock
    with exclusive_lock(args.output, "model",
                        waiting=lambda msg: print(f"tcg-bt learn: {msg}", file=sys.stderr)):
        return _learn(args)


def _learn(args) -> int:
    from ..demonstrations import iter_demonstrations
    from ..learning import learn
    from ..limits import MAX_SECONDS
    from ..model import load, save
    if not 0 <= args.tolerance <= MAX_SECONDS:    # also NaN; learn() says the same in the library
        raise InputError(f"tolerance must be a finite number >= 0 and <= {MAX_SECONDS:g}, "
                         f"got {args.tolerance}", field="--tolerance")
    if args.output:
        _check_output(args.output, "-o", "model")      # before the reading and learning, not after
    base = load(args.update) if args.update else None
    if args.bag:
        if args.jobs != 1:
            raise InputError("--jobs splits files and folders of demonstrations, not --bag", field="--jobs")
        from ..ros.bags import read_bags
        demos, trans = read_bags(args.bag, robot_topic=args.robot_topic, human_topic=args.human_topic,
                                 transitions=_transitions(args.transitions),
                                 session_topic=args.session_topic)
        demos_from = [str(b) for b in args.bag]
    else:
        if not args.demos:
            raise InputError("give demonstration files or folders, or --bag", field="DEMOS")
        given = _transitions(args.transitions)
        if base is not None:
            given = sorted(set(given) | set(base.transitions))
        # one demonstration at a time, into learn's one streaming pass; --jobs N parses on N
        # processes (the same demonstrations); a bad file still stops it before anything is written
        if args.jobs != 1:
            from ..demonstrations.parallel import ParallelStream
            demos = ParallelStream(args.demos, given, args.jobs)
            if args.verbose and args.jobs == "auto":
                print(f"tcg-bt learn: --jobs auto: {demos.jobs} process(es) for "
                      f"{demos.text_files} text files", file=sys.stderr)
        else:
            demos = iter_demonstrations(args.demos, given)
        _tell_listing("learn", demos.listing, args.verbose)
        trans = demos.transitions
        demos_from = [str(p) for p in args.demos]
    import warnings
    from ..checks import CoverageWarning, LearningWarning, warn_coverage
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LearningWarning)
        if base is not None:
            from ..learning import update
            model = update(base, demos, trans, source=args.update)
        else:
            clean = ()
            if args.perceived and args.perception_from:    # weighed in the joint learning
                clean = iter_demonstrations(args.perception_from, trans)
                _tell_listing("learn", clean.listing, args.verbose)
            model = learn(demos, trans, tolerance=args.tolerance,
                          fallback=None if args.fallback == "end" else args.fallback,
                          sources=demos_from, keep_statistics=args.keep_statistics,
                          perceived=args.perceived, clean=clean)
        warn_coverage(model)      # what the set did not cover (told; --strict ignores it)
    found, covered = [], []       # each message once (learning may have said it already)
    for w in caught:
        if issubclass(w.category, LearningWarning) and str(w.message) not in found + covered:
            (covered if issubclass(w.category, CoverageWarning) else found).append(str(w.message))
    if args.perception_from and not (args.perceived and base is None):
        # the perception model from clean recordings instead
        from ..perception import calibrate
        clean = iter_demonstrations(args.perception_from, trans)
        _tell_listing("learn", clean.listing, args.verbose)
        model = calibrate(model, clean)
    elif base is not None and base.perception is not None and base.perception.calibrated:
        found.append(f"{args.update}: its perception model was calibrated on "
                     f"{base.perception.calibrated} clean demonstrations; without --perception-from "
                     f"this update learns it from the demonstrations counted")
    for w in caught:
        if not issubclass(w.category, LearningWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    for msg in found + covered:
        print(f"warning: {msg}", file=sys.stderr)
    if found and args.strict:   # coverage warnings describe a valid set: not counted
        raise InputError(f"{len(found)} warning(s) with --strict: nothing written", field="--strict")
    if args.output:
        save(model, args.output)
        n = len(demos) if isinstance(demos, list) else demos.demonstrations
        print(f"learned {len(model.nodes)} nodes, {len(model.edges)} edges from "
              f"{n} demonstrations -> {args.output}", file=sys.stderr)
    else:
        from ..model import checked_dumps
        sys.stdout.write(checked_dumps(model, "<stdout>"))
    return 0


MAX_TOLD = 10       # files met twice named one by one; then how many more


def _tell_listing(command: str, listing, verbose: bool) -> None:
    """Warn about the files met twice (read once); with -v, list the files of the folders
    that were skipped (names not ending in .txt, .yaml, .yml)."""
    from ..demonstrations import DEMO_SUFFIXES
    said = listing.messages()
    for msg in said[:MAX_TOLD]:
        print(f"tcg-bt {command}: warning: {msg}", file=sys.stderr)
    if len(said) > MAX_TOLD:
        print(f"tcg-bt {command}: warning: {len(said) - MAX_TOLD} more file(s) given twice, "
              f"each read once", file=sys.stderr)
    if verbose:
        for path in listing.skipped:
            print(f"tcg-bt {command}: skipped {path}: not a demonstration file (names end in "
                  f"{', '.join(DEMO_SUFFIXES)})", file=sys.stderr)


def _cmd_show(args) -> int:
    from ..model import load
    model = load(args.model)
    for line in model.dot_lines() if args.dot else model.describe_lines():
        print(line)             # as they come: a big model's text is never whole in memory
    return 0


def _cmd_replay(args) -> int:
    from ..demonstrations import Listing, read_demonstrations
    from ..model import load
    from ..replay import replay
    model = load(args.model)
    listing = Listing()
    try:
        demos, _ = read_demonstrations(args.demos, model.transitions, listing)
    except InputError as exc:
        if "never occurs" not in exc.reason:
            raise
        demos = None
    if demos is None or not any(a.label in model.nodes for d in demos for a in d.robot_actions):
        raise InputError(f"model and demonstrations do not match: the model's actions are "
                         f"{', '.join(model.actions)} and transitions {', '.join(model.transitions)}",
                         field="DEMOS")
    _tell_listing("replay", listing, False)
    from ..policy import PolicySelector
    report = replay(model, demos, selector=PolicySelector(model, perception=not args.no_perception_model))
    if args.json:
        import json
        print(json.dumps(report.to_dict(), indent=2))
    else:
        print(format_report(report))
    return 0


def format_report(report) -> str:
    lines = []
    for r in report.results:
        mark = "ok " if r.match else "BAD"
        lines.append(f"{mark} {r.name}: {' '.join(r.produced)}"
                     + ("" if r.match else f"  [{r.reason}; recorded {' '.join(r.recorded)}]"))
    d = report.to_dict()
    lines.append(f"reproduced {d['reproduced']}/{d['demos']} sessions ({100 * d['rate']:.1f}%), "
                 f"decisions {d['decisions_correct']}/{d['decisions']} correct in closed loop "
                 f"(teacher-forced {d['teacher_forced_correct']}/{d['decisions']})")
    return "\n".join(lines)


def _cmd_demos(args) -> int:
    """`demos TASK OUT`: written into a temporary folder beside OUT, then moved into place
    (`tcg_bt.files.staged_folder`): an OS error is exit 2 naming OUT, nothing half-written."""
    if args.task == "random":
        return _cmd_demos_random(args)
    from sim_humans.operator import TRANSITIONS, generate, write_set
    from ..files import check_folder_target, staged_folder
    check_folder_target(args.out, "demonstrations", "OUT")     # before the sessions are made
    if args.n < 1:
        raise InputError(f"--n must be at least 1, got {args.n}", field="--n")
    if args.split is not None and not 0 < args.split < args.n:
        raise InputError(f"--split must be between 1 and {args.n - 1}, got {args.split}", field="--split")
    if args.retracts < 1:
        raise InputError(f"--retracts must be at least 1, got {args.retracts}", field="--retracts")
    for flag, value, lo, hi in (("--n", args.n, 1, 1_000_000), ("--items", args.items, 1, 100),
                                ("--max-prompts", args.max_prompts, 0, 100),
                                ("--retracts", args.retracts, 1, 100)):
        if not lo <= value <= hi:
            raise InputError(f"{flag} must be between {lo} and {hi}, got {value}", field=flag)
    extra = {"retracts": args.retracts} if args.task == "handover" else {}
    try:
        demos = generate(args.task, args.n, args.seed, max_prompts=args.max_prompts, items=args.items,
                         population=args.population, **extra)
    except (ValueError, RuntimeError) as exc:   # RuntimeError: no session of those options
        raise InputError(str(exc)) from None
    trans = TRANSITIONS[args.task]
    if args.perception:
        demos = _perceived_demos(demos, args.perception, args.seed, trans)
    with staged_folder(args.out, "demonstrations", "OUT") as out:
        if args.split is None:
            write_set(demos, out, fmt=args.format, transitions=trans)
        else:
            write_set(demos[:args.split], Path(out) / "train", fmt=args.format, transitions=trans)
            write_set(demos[args.split:], Path(out) / "validation", fmt=args.format,
                      transitions=trans)
    print(f"wrote {len(demos)} {args.task} demonstrations to {args.out}", file=sys.stderr)
    return 0


def _cmd_demos_random(args) -> int:
    """`tcg-bt demos random OUT --seed S`: a random protocol (`sim_humans.random_tasks`),
    its training pool (OUT/train, --split sessions), held-out sessions covering its steps
    (OUT/validation) and OUT/protocol.yaml: the rules, the transitions, which held-out
    sessions the pool can teach."""
    from sim_humans import random_tasks
    from ..files import check_folder_target, staged_folder
    check_folder_target(args.out, "demonstrations", "OUT")     # before the sessions are made
    n = args.n if args.n != 20 else 100          # the default: 100 sessions, 70 to train
    split = args.split if args.split is not None else int(0.7 * n)
    if not 1 <= n <= 100_000 or not 0 < split < n:
        raise InputError(f"--n must be 1 to 100000 and --split between 1 and {n - 1}, "
                         f"got {n} and {split}", field="--split")
    task = random_tasks.draw_task(args.seed)
    train = random_tasks.generate(task, split, 1)
    held = random_tasks.heldout(task, n - split, 2)
    with staged_folder(args.out, "demonstrations", "OUT") as out:
        random_tasks.write(task, train, held, out)
    learnable = sum(random_tasks.learnable(train, held))
    print(f"wrote random task {task.name} ({len(task.actions)} actions, transitions "
          f"{','.join(task.transitions)}): {split} training and {n - split} held-out sessions "
          f"({learnable} learnable) to {args.out}; rules in {Path(args.out) / 'protocol.yaml'}",
          file=sys.stderr)
    return 0


def _perceived_demos(demos, name: str, seed: int, transitions):
    """`tcg-bt demos --perception PROFILE`: the demonstrations as recorded through that
    recogniser or detector (sim_humans.noise; seeded by --seed)."""
    import random
    from sim_humans.noise import PerceptionNoise, corrupt_demonstration, profile
    try:
        noise = PerceptionNoise(profile(name), random.Random(f"{seed}:perception:{name}"), transitions)
    except ValueError as exc:
        raise InputError(str(exc), field="--perception") from None
    out, total = [], {}
    for d in demos:
        d, report = corrupt_demonstration(d, noise)
        out.append(d)
        for k, n in report.items():
            total[k] = total.get(k, 0) + n
    print(f"perception {name}: " + ", ".join(f"{k} {n}" for k, n in sorted(total.items())),
          file=sys.stderr)
    return out


def _cmd_experiments(args) -> int:
    import time
    from .experiments import Config, format_table, plot, run, terminal_progress, to_json
    if args.plot is not None:       # also "": exit 2, not no plot
        try:
            import matplotlib  # noqa: F401  (checked before the run, not after it)
        except ImportError:
            raise InputError("--plot needs matplotlib: pip install 'tcg-bt[plot]'", field="--plot")
        _check_output(args.plot, "--plot", "plot")    # before the run, not after it
    if args.curve:
        return _curve(args)
    if args.generated is not None:
        return _generated(args)
    config = Config.quick(args.seed) if args.quick else Config(seed=args.seed)
    import dataclasses
    if args.tree:
        config = dataclasses.replace(config, tree=True)
    config = _perception_config(config, args)
    show = not args.no_progress and sys.stderr.isatty()
    t0 = time.perf_counter()
    rows = run(config, progress=terminal_progress() if show else None)
    if args.plot:
        plot(rows, args.plot)       # atomic_write: an OS error is an InputError naming it
    if args.json:
        import json
        out = to_json(rows)
        if args.no_failures:        # the rows' figures only (the docs commit this: a few 10 KB)
            for row in out["rows"]:
                del row["failures"]
        print(json.dumps(out, indent=2))
    else:
        print(format_table(rows))
    print(f"experiments: {len(rows)} rows in {time.perf_counter() - t0:.1f} s"
          + (f", plot -> {args.plot}" if args.plot else ""), file=sys.stderr)
    return 0


def _generated(args) -> int:
    """`tcg-bt experiments --generated N`: N random protocols (`tcg_bt.programs.generated`)."""
    import time
    from .generated import format_report, run_generated
    if not 1 <= args.generated <= 10_000:
        raise InputError(f"--generated must be 1 to 10000 tasks, got {args.generated}",
                         field="--generated")
    t0 = time.perf_counter()
    show = not args.no_progress and sys.stderr.isatty()
    progress = (lambda k, n: print(f"\rgenerated task {k}/{n}", end="", file=sys.stderr)) \
        if show else None
    report = run_generated(args.generated, seed=args.seed - 1 if args.seed else 0,
                           progress=progress, checked=2 if args.quick else 10)
    if show:
        print(file=sys.stderr)
    import json
    print(json.dumps(report.to_dict(), indent=2) if args.json else format_report(report))
    print(f"experiments --generated: {args.generated} tasks in {time.perf_counter() - t0:.1f} s",
          file=sys.stderr)
    return 0


def _curve(args) -> int:
    """`tcg-bt experiments --curve`: the learning curve of `tcg_bt.programs.curve`."""
    import time
    from .curve import (CurveConfig, format_summary, plot_curve, run_curve, summarize,
                        terminal_progress, to_json)
    config = CurveConfig.quick(args.seed) if args.quick else CurveConfig(seed=args.seed)
    show = not args.no_progress and sys.stderr.isatty()
    t0 = time.perf_counter()
    rows = run_curve(config, progress=terminal_progress() if show else None)
    summary = summarize(rows)
    if args.plot:
        plot_curve(summary, args.plot)
    if args.json:
        import json
        print(json.dumps(to_json(rows, config), indent=2))
    else:
        print(format_summary(summary))
    print(f"curve: {len(rows)} rows in {time.perf_counter() - t0:.1f} s"
          + (f", plot -> {args.plot}" if args.plot else ""), file=sys.stderr)
    return 0


def _perception_config(config, args):
    """--no-perception-model, --kinds, --noise, --profiles, --repeats of `tcg-bt experiments`."""
    import dataclasses
    from sim_humans.noise import PROFILES
    profiles = tuple(p.strip() for p in (args.profiles or "").split(",") if p.strip())
    for name in profiles + (() if args.noise == "legacy" else (args.noise,)):
        if name not in PROFILES:
            raise InputError(f"unknown perception profile {name!r}, expected one of "
                             f"{', '.join(sorted(PROFILES))}", field="--profiles")
    if args.repeats is not None and args.repeats < 1:
        raise InputError(f"--repeats must be at least 1, got {args.repeats}", field="--repeats")
    train_noise = tuple(p.strip() for p in (args.train_noise or "").split(",") if p.strip())
    for name in train_noise:
        if name != "legacy" and name not in PROFILES:
            raise InputError(f"unknown noise {name!r}, expected legacy or one of "
                             f"{', '.join(sorted(PROFILES))}", field="--train-noise")
    return dataclasses.replace(config, perception=not args.no_perception_model, kinds=args.kinds,
                               noise=args.noise, profiles=profiles, train_noise=train_noise,
                               noise_repeats=args.repeats or config.noise_repeats,
                               recoverable=args.recoverable)


def _cmd_bench(args) -> int:
    from . import bench
    result = bench.run(quick=args.quick, as_json=args.json)
    if args.json:
        import json
        print(json.dumps(result))
    else:
        print(bench.format_table(result))
    return 0


MIN_HZ = 0.01      # `run --hz`: at least one tick every 100 simulated seconds


def _cmd_run(args) -> int:
    from .run import run_command
    _check_run_numbers(args)
    if not args.ascii and _ascii_stdout():      # trees in ASCII where stdout is not UTF-8
        args.ascii = True
    return run_command(args)


def _check_run_numbers(args) -> None:
    """`run --hz` not below `MIN_HZ`; the numbers of a `--human` script (durations,
    delay:duration) finite and at most a simulated day. A file or folder is read as such."""
    import math
    import os
    import re
    from .run import MAX_SIM_SECONDS
    if math.isfinite(args.hz) and 0 < args.hz < MIN_HZ:
        raise InputError(f"--hz must be at least {MIN_HZ:g} (a tick every {1 / MIN_HZ:g} s), "
                         f"got {args.hz:g}", field="--hz")
    spec = args.human
    if not spec or os.path.exists(spec):
        return
    for piece in re.split(r"[\s,:@]+", spec):
        try:
            value = float(piece)
        except ValueError:
            continue
        if not math.isfinite(value) or abs(value) > MAX_SIM_SECONDS:
            raise InputError(f"{piece!r} is not a number of seconds (finite, at most "
                             f"{MAX_SIM_SECONDS:g})", field="--human")


def _cmd_ros(args) -> int:
    from .ros import overrides_of, run
    return run(overrides_of(args), ["--ros-args", *args.ros_args] if args.ros_args else [],
               lifecycle=args.lifecycle)


MAX_SOAK = 1_000_000     # `soak --n`: sessions of one run


def _cmd_soak(args) -> int:
    from .soak import run_soak
    if not 1 <= args.n <= MAX_SOAK:      # as demos --n: a run that ends (10,000 take ~1 min)
        raise InputError(f"--n must be between 1 and {MAX_SOAK}, got {args.n}", field="--n")
    r = run_soak(args.n, seed=args.seed, trace=args.trace,
                 log=lambda line: print(line, file=sys.stderr))
    if args.json:
        import json
        print(json.dumps(r.to_dict()))
    else:
        print(f"{r.sessions} sessions in {r.seconds:.1f} s ({r.sessions / r.seconds:.0f}/s): "
              f"{r.exceptions} exceptions, {r.not_ended} not ended, outcomes {r.outcomes}, "
              f"memory {r.memory_kib[0]:.0f} -> {r.memory_kib[-1]:.0f} KiB "
              f"({r.memory_growth_kib:+.0f} KiB after warm-up)")
        if r.first_error:
            print(f"first error: {r.first_error}")
    return 1 if r.exceptions or r.not_ended else 0


def command_of(argv: Sequence[str]) -> str:
    """The subcommand `argv` names (its first word that is not an option: the top level has
    no option taking a value), or "" (`tcg-bt --help`)."""
    return next((str(a) for a in argv if not str(a).startswith("-")), "")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The whole parser; given the `command` about to run (`command_of`), every subcommand
    but that one is named with its help and nothing more: building the arguments costs
    start-up time, and some come from modules that only their command needs (`tcg_bt.tasks`
    for `demos`, `tcg_bt.ros.parameters` for `ros`, `ros_ctl`)."""
    from .. import __version__
    p = argparse.ArgumentParser(prog="tcg-bt", description=__doc__)
    p.add_argument("--version", action="version", version=f"tcg-bt {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    def chosen(name: str) -> bool:
        return command is None or command == name

    s = sub.add_parser("learn", help="learn a model from demonstrations (Algorithm 1)")
    if chosen("learn"):
        s.add_argument("demos", nargs="*", metavar="DEMOS", help="demonstration files or folders")
        s.add_argument("-o", "--output", help="model file to write (default: print it)")
        s.add_argument("--transitions", help="comma-separated transition labels (text format)")
        s.add_argument("--tolerance", type=float, default=0.05,
                       help="end points closer than this (s) count as equal (default 0.05)")
        s.add_argument("--fallback", default="auto",
                       help="action when nothing can be inferred: auto (ABORT if present), a label, or end")
        s.add_argument("--keep-statistics", action="store_true",
                       help="store what the model was counted from, so that --update can add to it")
        s.add_argument("--update", metavar="MODEL",
                       help="add DEMOS to a model learned with --keep-statistics (no old files needed)")
        s.add_argument("--strict", action="store_true",
                       help="treat learning-time warnings (see tcg_bt.checks) as errors: exit 2")
        s.add_argument("--bag", nargs="+", help="rosbag2 recordings to learn from instead of files")
        s.add_argument("--robot-topic", default="/robot/action")
        s.add_argument("--human-topic", default="/human/action")
        s.add_argument("--session-topic", default=None, help="topic whose messages separate sessions")
        s.add_argument("--jobs", type=_jobs, nargs="?", const="auto", default=1, metavar="N",
                       help="read and parse the files on N processes (same model; default 1); "
                            "--jobs alone or --jobs auto: as many as pay for the corpus size and the "
                            "idle cores (often 1: never slower than one process)")
        s.add_argument("--perception-from", nargs="+", metavar="CLEAN",
                       help="learn the perception model from these clean (hand-checked) recordings "
                            "instead of DEMOS (see docs/perception.md)")
        s.add_argument("--perceived", action="store_true",
                       help="DEMOS were recorded through the robot's recogniser: learn perception and "
                            "TCG together (fragments the teacher ignored; --perception-from weighs more)")
        s.add_argument("-v", "--verbose", action="store_true",
                       help="list the files of the folders that were skipped (not .txt, .yaml, .yml)")
        s.set_defaults(func=_cmd_learn)

    s = sub.add_parser("show", help="print a model's nodes and edges")
    if chosen("show"):
        s.add_argument("model")
        s.add_argument("--dot", action="store_true", help="Graphviz DOT instead of text")
        s.set_defaults(func=_cmd_show)

    s = sub.add_parser("replay", help="replay held-out demonstrations through a model (sec. VI-A)")
    if chosen("replay"):
        s.add_argument("model")
        s.add_argument("demos", nargs="+", metavar="DEMOS")
        s.add_argument("--json", action="store_true")
        s.add_argument("--no-perception-model", action="store_true",
                       help="take every detection as it comes (no merge, gate or hold)")
        s.set_defaults(func=_cmd_replay)

    s = sub.add_parser("demos", help="write a simulated demonstration set")
    if chosen("demos"):
        # the tasks' registry, not the simulator (importing sim_humans costs every command
        # ~80 ms of start-up, py_trees included); `sim_humans` simulates each of these tasks
        from ..tasks import names as task_names
        s.add_argument("task", choices=list(task_names()) + ["random"],
                       help="a simulated task, or random: a protocol drawn from --seed")
        s.add_argument("out")
        s.add_argument("--n", type=int, default=20)
        s.add_argument("--seed", type=int, default=0)
        s.add_argument("--max-prompts", type=int, default=4)
        s.add_argument("--items", type=int, default=6)
        s.add_argument("--retracts", type=int, default=3,
                       help="handover: give up (say_Sorry) after the k-th Retract_Arm (default 3)")
        s.add_argument("--population", choices=list(POPULATIONS), default="default",
                       help="default: the shipped sets' people; varied: a personality per session")
        s.add_argument("--format", choices=["text", "yaml"], default="text")
        s.add_argument("--split", type=int, help="write the first K to OUT/train, the rest to OUT/validation")
        s.add_argument("--perception", metavar="PROFILE",
                       help="record the demonstrations through a simulated recogniser: speech or vision")
        s.set_defaults(func=_cmd_demos)

    s = sub.add_parser("experiments", help="section VI on simulated data: TCG vs baselines, with noise")
    if chosen("experiments"):
        s.add_argument("--json", action="store_true", help='print {"rows": [...]} instead of the table')
        s.add_argument("--no-failures", action="store_true",
                       help="--json without each row's list of the sessions not reproduced")
        s.add_argument("--plot", metavar="FILE", help="draw success rate vs noise into a PNG (matplotlib)")
        s.add_argument("--quick", action="store_true", help="fewer sessions (for CI)")
        s.add_argument("--seed", type=int, default=1, help="seed of every demonstration set (default 1)")
        s.add_argument("--no-progress", action="store_true", help="no progress line on stderr")
        s.add_argument("--tree", action="store_true",
                       help="run the noise-free sessions closed-loop through the behaviour tree (100 Hz)")
        s.add_argument("--generated", type=int, metavar="N",
                       help="N random protocols (sim_humans.random_tasks, seeds from --seed - 1): "
                            "learnable held-out sessions reproduced from 5, 10 and 80 demonstrations, "
                            "with the policy's rules checked")
        s.add_argument("--curve", action="store_true",
                       help="the learning curve instead: 3..all demonstrations, 10 draws, three tasks, "
                            "reproduced among learnable held-out sessions (varied population)")
        s.add_argument("--no-perception-model", action="store_true",
                       help="the selector takes every detection as it comes (no merge, gate or hold)")
        s.add_argument("--kinds", action="store_true",
                       help="also one TCG row per noise kind alone, at every noise level")
        s.add_argument("--noise", default="legacy",
                       help="noise of the noisy rows: legacy (one rate for every kind, default), or "
                            "a profile (speech, vision, recoverable) with every kind at the row's level")
        s.add_argument("--profiles", metavar="P,Q",
                       help="rows with these profiles (speech, vision, recoverable) on training and validation alike")
        s.add_argument("--train-noise", metavar="P,Q",
                       help="rows learned from training sets recorded through these (legacy, speech, "
                            "vision) at each noise level, replayed clean and through the same noise")
        s.add_argument("--repeats", type=int, help="noise draws per session (default 25, --quick 1)")
        s.add_argument("--recoverable", action="store_true",
                       help="also rows with only recoverable noise (the recoverable profile) at each "
                            "noise level, through a TCGSelector tree ticked at 10 Hz")
        s.set_defaults(func=_cmd_experiments)
    s = sub.add_parser("soak", help="many random simulated sessions: exceptions, hangs, memory")
    if chosen("soak"):
        s.add_argument("--n", type=int, default=10_000)
        s.add_argument("--seed", type=int, default=0)
        s.add_argument("--trace", action="store_true", help="measure the Python heap with tracemalloc")
        s.add_argument("--json", action="store_true")
        s.set_defaults(func=_cmd_soak)

    s = sub.add_parser("bench", help="benchmarks: learning, decisions, ticks, sessions, ROS loop")
    if chosen("bench"):
        s.add_argument("--json", action="store_true", help="one flat JSON object on stdout")
        s.add_argument("--quick", action="store_true", help="small sizes, for CI")
        s.set_defaults(func=_cmd_bench)

    s = sub.add_parser("run", help="tick a behaviour tree on the simulated clock, showing its status")
    if chosen("run"):
        s.add_argument("tree", metavar="TREE",
                       help="object_naming, packaging, or a tree file (.py with build(), .xml)")
        s.add_argument("--model", help="model file (default for the shipped trees: the task's model)")
        s.add_argument("--human", default=None,
                       help='simulated human: random (default; an XML tree keeps its own script=), none, '
                            'or a script such as "incorrect, silent, correct@overlap" or inspections '
                            '"5, 2.5, 0.4:12" (durations or delay:duration)')
        s.add_argument("--seed", type=int, default=0, help="seed of the random human (default 0)")
        s.add_argument("--hz", type=float, default=10.0, help="tick rate on the simulated clock (default 10)")
        s.add_argument("--max-time", type=float, default=600.0, help="simulated seconds before a run is cut")
        s.add_argument("--ascii", action="store_true", help="draw the trees in ASCII instead of unicode")
        s.add_argument("--quiet", action="store_true", help="print only the robot actions at the end")
        s.add_argument("--json", action="store_true", help="print the run as JSON (no trees)")
        s.add_argument("--no-perception-model", action="store_true",
                       help="the selector takes every detection as it comes (no merge, gate or hold)")
        s.set_defaults(func=_cmd_run)

    ros_help = "run a learned TCG tree as a ROS 2 node (rclpy)"
    if chosen("ros"):
        from ..ros.parameters import add_arguments, epilog
        s = sub.add_parser("ros", help=ros_help,
                           formatter_class=argparse.RawDescriptionHelpFormatter, epilog=epilog())
        add_arguments(s)
        s.add_argument("--ros-args", dest="ros_args", nargs=argparse.REMAINDER, default=None,
                       help="ROS arguments: -p NAME:=VALUE, -r __ns:=/robot, --params-file F ...")
        s.set_defaults(func=_cmd_ros)
    else:
        sub.add_parser("ros", help=ros_help)

    ctl_help = "drive a running node from the shell: start, stop, state and lifecycle transitions (rclpy clients)"
    if chosen("ros-ctl"):
        from . import ros_ctl
        s = sub.add_parser("ros-ctl", help=ctl_help, description=ros_ctl.__doc__,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        ros_ctl.add_arguments(s)
        s.set_defaults(func=ros_ctl.main)
    else:
        sub.add_parser("ros-ctl", help=ctl_help)
    return p


INTERRUPTED = 130   # Ctrl-C: 128 + SIGINT, as a shell reports a command it interrupted
BROKEN_PIPE = 141   # the reader of stdout went away (`show M | head`): 128 + SIGPIPE, quietly


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command. Its status: 0, 1 (a `TCGError` that is not about the input; `soak`
    with exceptions), 2 (bad input or any OS error: one line naming the path and the
    reason), `INTERRUPTED` (Ctrl-C at any moment: one line, `interrupted`) or `BROKEN_PIPE`
    (stdout closed by its reader: nothing said). Never a traceback for these."""
    command = "?"
    try:
        parser = build_parser(command_of(sys.argv[1:] if argv is None else argv))
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:   # argparse already said what is wrong; its status is 2
            return int(exc.code or 0)
        command = args.command
        _complete_stdout()
        _ascii_stdout()
        rc = args.func(args)
        sys.stdout.flush()          # a closed pipe is told here, not at the interpreter's exit
        return rc
    except BrokenPipeError:
        return _broken_pipe()
    except InputError as exc:
        return _say(f"tcg-bt {command}: error: {exc}", 2)
    except TCGError as exc:
        return _say(f"tcg-bt {command}: error: {exc}", 1)
    except OSError as exc:          # one the command did not name itself
        said = _os_error(exc)
        if exc.filename is None and not _stdout_settled():
            said = f"<stdout>: {said}"      # a full disk under `tcg-bt show M > FILE`
        return _say(f"tcg-bt {command}: error: {said}", 2)
    except KeyboardInterrupt:
        return _interrupted(command)


def _say(line: str, status: int) -> int:
    try:
        print(line, file=sys.stderr)
    except BrokenPipeError:         # stderr is a closed pipe too: nothing to tell it
        pass
    except KeyboardInterrupt:
        return _interrupted()
    return status


def _os_error(exc: OSError) -> str:
    """`PATH: REASON` of an OS error (both paths of a rename)."""
    import errno
    reason = "disk full" if exc.errno == errno.ENOSPC else (exc.strerror or str(exc))
    paths = [os.fsdecode(f) for f in (exc.filename, exc.filename2) if f is not None]
    return f"{' -> '.join(paths)}: {reason}" if paths else reason


def _interrupted(command: str = "?") -> int:
    """Ctrl-C: one line and `INTERRUPTED`; a second Ctrl-C while it is said is ignored."""
    import signal
    try:
        before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except (ValueError, OSError):   # not the main thread: nothing to mask
        before = None
    try:
        # before the command is known (Ctrl-C while the arguments are parsed): no name
        print("tcg-bt: interrupted" if command == "?" else f"tcg-bt {command}: interrupted",
              file=sys.stderr)
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
    finally:
        if before is not None:
            signal.signal(signal.SIGINT, before)
    return INTERRUPTED


def _complete_stdout() -> None:
    """Buffer stdout when Python was told not to (PYTHONUNBUFFERED, -u): unbuffered, a
    write the file system cuts short (a full disk, `ulimit -f`) loses the rest without an
    error, and `learn > M` left a truncated model with exit 0. Line-buffered, so progress
    lines still come as they are printed. And a character stdout cannot encode is written
    as a backslash escape, never a UnicodeEncodeError."""
    import io
    out = sys.stdout
    if isinstance(getattr(out, "buffer", None), io.FileIO) and type(out) is io.TextIOWrapper:
        try:
            sys.stdout = io.TextIOWrapper(io.BufferedWriter(out.buffer), encoding=out.encoding,
                                          errors=out.errors, line_buffering=True)
        except (ValueError, OSError):
            pass
    out = sys.stdout
    if getattr(out, "errors", None) == "strict" and hasattr(out, "reconfigure"):
        try:        # a file name that is not UTF-8 (x\xff.txt) in replay's report, under
            out.reconfigure(errors="backslashreplace")     # PYTHONIOENCODING=utf-8
        except (ValueError, OSError):
            pass


def _stdout_settled() -> bool:
    """Flush stdout; False if it cannot be written (then it points at /dev/null, so that the
    interpreter's own flush at exit cannot fail again: `Exception ignored`, status 120)."""
    try:
        sys.stdout.flush()
        return True
    except (OSError, ValueError):
        _quiet_stdout()
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return False


def _broken_pipe() -> int:
    _quiet_stdout()
    return BROKEN_PIPE


def _quiet_stdout() -> None:
    """Point stdout at /dev/null, so that flushing what is left at the interpreter's exit
    cannot fail on a closed pipe (and print `Exception ignored ...`)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):   # replaced by a test: nothing to do
        return
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, fd)
        os.close(null)
    except OSError:
        pass


def _ascii_stdout() -> bool:
    """True when stdout cannot encode what tcg-bt may print beyond ASCII (`LANG=C` without
    UTF-8 mode, `PYTHONIOENCODING=ascii`, a latin-1 terminal): it is then set to write
    backslash escapes for any such character (a label), and the commands that draw use
    ASCII symbols (`run` draws its trees with `--ascii`)."""
    out = sys.stdout
    try:
        "\u2713\u00b7\u2500".encode(out.encoding or "ascii")
        return False
    except (UnicodeEncodeError, LookupError):
        pass
    except (AttributeError, TypeError):
        return False
    reconfigure = getattr(out, "reconfigure", None)
    if reconfigure is not None:
        try:
            reconfigure(errors="backslashreplace")
        except (ValueError, OSError):
            pass
    return True


if __name__ == "__main__":
    sys.exit(main())
