"""The node's parameters and command line, without rclpy.

Kept apart from `tcg_bt.ros.node` (which needs rclpy) so that ``tcg-bt --help`` and
every other command work on a machine without ROS, and so that bad input is found
before rclpy starts: `check_params_files` reads every ``--params-file`` the way rcl
will, and a missing or malformed one is an `InputError` naming the file (exit 2)
instead of rcl's traceback.
"""
from __future__ import annotations

import argparse
import math
import re
from typing import Any, Sequence

from ..errors import InputError

EXECUTORS = ("topics", "sim", "action")
# a topic name rclpy takes (absolute, relative or private); anything else makes rclpy raise
# when the node makes its publisher or subscription
TOPIC = re.compile(r"(~|~/[A-Za-z_][A-Za-z0-9_]*|/?[A-Za-z_][A-Za-z0-9_]*)(/[A-Za-z_][A-Za-z0-9_]*)*")
TIMEOUT_MEANS = ("failed", "done")

# name: (default, description). Every one can be set with `--ros-args -p name:=value`.
PARAMETERS: dict[str, tuple[object, str]] = {
    "model": ("", "the model file to load (tcg-bt learn -o MODEL), or a shipped model's name "
                  "(object_naming, packaging, handover); required"),
    "tree": ("tcg", "the tree: tcg (a TCGSelector over one robot-action leaf per model "
                    "action), object_naming, packaging, or a .py/.xml tree file"),
    "tick_hz": (10.0, "periodic tick rate in Hz of ROS time"),
    "tolerance": (-1.0, "ITR tolerance in s used when acting; negative: the model's own"),
    "fallback": ("auto", "action when nothing can be inferred: auto (the model's, ABORT if "
                         "it has one), an action label, or end (end the session as failed)"),
    "executor": ("topics", "how robot actions run: topics (command/done topics of a driver), "
                           "action (one ROS action goal per action, see action_goals) "
                           "or sim (the model's mean duration times time_scale on the clock)"),
    "command_topic": ("~/command", "topic the action label is sent on to start it ('' stops it)"),
    "done_topic": ("~/done", "topic the driver reports LABEL (done) or !LABEL (failed) on"),
    "command_format": ("label", "what the command topic carries: label, label_id (LABEL#ID), "
                                "or json (the whole command: action, robot, phrase, gesture, "
                                "motion, duration, id); a driver that echoes the id in its done "
                                "report (LABEL#ID) never has a stopped action's late report "
                                "taken for the next one's"),
    "action_timeout": (0.0, "s after which an action with no done report (topics) or no "
                            "result (action) fails; 0: twice the model's mean duration plus 2 s"),
    "action_timeout_means": ("failed", "topics executor: what an action_timeout means: failed "
                                       "(stop sent, session failed) or done (the action counts "
                                       "as finished, the old behaviour)"),
    "action_goals": ("", "action executor: YAML file mapping each robot action (and default) "
                         "to {server, type, goal}"),
    "server_timeout": (5.0, "action executor: s to wait for an action server when its goal "
                            "is due before the action fails, and for the server to accept a "
                            "sent goal; both executors: s the driver or a server may be "
                            "missing before /diagnostics reports ERROR"),
    "cancel_timeout": (5.0, "action executor: s a canceled goal (stopped, preempted, timed "
                            "out) may take to end before the next goal for its server fails "
                            "instead of waiting (one goal at a time per server)"),
    "time_scale": (1.0, "sim executor: action durations are the model's means times this"),
    "wait_for_driver": (True, "topics executor: start the session only once a driver "
                              "subscribes to the command topic"),
    "autostart": (True, "start sessions by themselves; false: only on the ~/start service"),
    "sessions": (1, "sessions autostart runs one after another (0: for ever) and, with "
                    "exit_when_done, after how many the node exits; ~/start always starts one "
                    "more"),
    "exit_when_done": (False, "exit (status 0) after the last session instead of idling"),
    "observations_key": ("", "blackboard list the observations are posted to; empty: "
                             "/tcg/observations, or a key of its own for a second node in "
                             "the same process"),
    "observation_convention": ("level", "what a bare LABEL on ~/observation means: level (going "
                                        "on now, '' ends it) or oneshot (a complete response "
                                        "that just ended: a speech recogniser's one result)"),
    "observation2_topic": ("", "a second perception topic with a convention of its own (say "
                               "~/speech for a recogniser, ~/observation staying vision's); "
                               "'': none"),
    "observation2_convention": ("oneshot", "what a bare LABEL on observation2_topic means: "
                                           "level or oneshot"),
    "oneshot_duration": (0.8, "s a complete response without timing lasts when the model has "
                              "no perception statistics for its label (else: the label's "
                              "median duration in training)"),
    "level_timeout": (0.5, "s after which a level-style label that was being repeated (a "
                           "detector at a rate) and is repeated no more ends at its last "
                           "message (or three of its intervals, if longer); 0: never"),
    "driver_grace": (1.0, "topics executor: s (of ROS and of steady time) an action started "
                          "with no driver subscribed waits for one (discovery) before it "
                          "fails; the command is sent again when a driver comes in time"),
    "perception_model": (True, "use the model's perception model (tcg_bt.perception: merge, "
                               "gate, bounded hold) when it has one; false: every detection "
                               "counts as it comes"),
    "diagnostics_hz": (1.0, "rate of /diagnostics, in Hz of steady (wall) time"),
    "silence_warning": (60.0, "s without any observation message during a session before "
                              "/diagnostics warns that perception is silent; 0: never"),
}

# Every number's allowed range: (low, high, unit). Rates are bounded below so that one
# period fits a timer (1e-300 Hz would overflow rcl's nanoseconds), times above so that a
# deadline stays a time (a day; a year for the silence warning); counts are integers.
RANGES: dict[str, tuple[float, float, str]] = {
    "tick_hz": (0.01, 1000.0, "Hz"),
    "diagnostics_hz": (0.01, 100.0, "Hz"),
    "tolerance": (-1e9, 3600.0, "s"),
    "action_timeout": (0.0, 86400.0, "s"),
    "server_timeout": (0.0, 86400.0, "s"),
    "cancel_timeout": (0.0, 86400.0, "s"),
    "time_scale": (1e-6, 1e6, ""),
    "silence_warning": (0.0, 31_536_000.0, "s"),
    "sessions": (0, 1_000_000_000, ""),
    "oneshot_duration": (0.001, 3600.0, "s"),
    "level_timeout": (0.0, 3600.0, "s"),
    "driver_grace": (0.0, 3600.0, "s"),
}
_INTEGERS = ("sessions",)
_FLOATS = tuple(n for n in RANGES if n not in _INTEGERS)
_BOOLS = ("wait_for_driver", "exit_when_done", "autostart", "perception_model")


def _number(name: str, v: Any) -> float | int:
    """`v` checked against RANGES[name]: `InputError` naming the parameter and its range."""
    lo, hi, unit = RANGES[name]
    integer = name in _INTEGERS
    what = "an integer" if integer else "a number"
    span = (f"[{lo}, {hi}]" if integer else f"[{lo:g}, {hi:g}]") + (f" {unit}" if unit else "")
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InputError(f"must be {what} in {span}, got {v!r}", field=name)
    if not math.isfinite(v) or not lo <= v <= hi:
        raise InputError(f"must be {what} in {span}, got {v!r}", field=name)
    if integer:
        if v != int(v):
            raise InputError(f"must be {what} in {span} (a count), got {v!r}", field=name)
        return int(v)
    return float(v)


def check(p: dict[str, Any]) -> dict[str, Any]:
    """The parameter values checked and converted; `InputError` naming the parameter."""
    p = dict(p)
    for name in RANGES:
        p[name] = _number(name, p[name])
    for name in _BOOLS:
        if not isinstance(p[name], bool):
            raise InputError(f"must be true or false, got {p[name]!r}", field=name)
    for name, (default, _doc) in PARAMETERS.items():
        if isinstance(default, str) and not isinstance(p[name], str):
            raise InputError(f"must be a string, got {p[name]!r}", field=name)
    if not p["model"]:
        raise InputError("no model given: --model MODEL or -p model:=MODEL", field="model")
    if p["command_format"] not in ("label", "label_id", "json"):
        raise InputError(f"must be label, label_id or json, got {p['command_format']!r}",
                         field="command_format")
    for name in ("observation_convention", "observation2_convention"):
        if p[name] not in ("level", "oneshot"):
            raise InputError(f"must be level or oneshot, got {p[name]!r}", field=name)
    if p["executor"] not in EXECUTORS:
        raise InputError(f"must be one of {', '.join(EXECUTORS)}, got {p['executor']!r}",
                         field="executor")
    if p["action_timeout_means"] not in TIMEOUT_MEANS:
        raise InputError(f"must be failed or done, got {p['action_timeout_means']!r}",
                         field="action_timeout_means")
    if p["executor"] == "action" and not p["action_goals"]:
        raise InputError("executor action needs a goals file: -p action_goals:=FILE",
                         field="action_goals")
    for name in ("command_topic", "done_topic", "observation2_topic"):
        if (p[name] or name != "observation2_topic") and not TOPIC.fullmatch(p[name]):
            raise InputError(f"must be a ROS topic name (parts of letters, digits and _, not "
                             f"beginning with a digit: /nao/done, ~/done, done), got "
                             f"{p[name][:80]!r}", field=name)
    if p["observations_key"] and not p["observations_key"].startswith("/"):
        raise InputError(f"must be an absolute blackboard key (/...), got "
                         f"{p['observations_key']!r}", field="observations_key")
    return p


def shipped_models() -> list[str]:
    """The names of the models shipped with the package (tcg_bt/models/NAME.yaml)."""
    from pathlib import Path
    return sorted(p.stem for p in (Path(__file__).resolve().parents[1] / "models").glob("*.yaml"))


def resolve_model(name: str) -> str:
    """The model file `name` means: the file itself when it exists, else the shipped model of
    that name (``object_naming``, as `tcg-bt run object_naming` takes it), else `name` (the
    loader then says the file is missing)."""
    from pathlib import Path
    if Path(name).exists() or "/" in name or name.endswith((".yaml", ".yml")):
        return name
    shipped = Path(__file__).resolve().parents[1] / "models" / f"{name}.yaml"
    return str(shipped) if name in shipped_models() else name


def unknown_parameters(given, declared) -> list[str]:
    """One message for each name in `given` (the overrides rclpy hands the node: ``-p`` and
    params files) that is not in `declared`, naming the closest declared one. rclpy would
    silently ignore them (allow_undeclared_parameters is false): a misspelt name would run
    with the default. ``qos_overrides.*`` names belong to rclpy and are left alone."""
    import difflib
    declared = sorted(declared)
    out = []
    for name in sorted(given):
        if name in declared or name.startswith("qos_overrides."):
            continue
        close = difflib.get_close_matches(name, declared, n=1, cutoff=0.6)
        out.append(f"unknown parameter {name!r}" + (f" (did you mean {close[0]!r}?)" if close
                                                    else f" (known: {', '.join(declared)})"))
    return out


def check_params_files(ros_args: Sequence[str]) -> None:
    """Read every ``--params-file FILE`` of the ROS arguments as rcl will: `InputError` naming
    the file (and the line) when it is missing, unreadable, not YAML or not shaped
    ``node: {ros__parameters: {...}}``."""
    args = list(ros_args)
    for i, a in enumerate(args):
        if a != "--params-file":
            continue
        if i + 1 >= len(args):
            raise InputError("--params-file needs a file name", field="--params-file")
        path = args[i + 1]
        # tcg_bt.files: a regular UTF-8 file (never a FIFO), YAML with alias and digit limits
        from ..files import read_text
        from ..yaml_reading import load_yaml
        data = load_yaml(read_text(path, "params file"), path, "params file is not valid YAML")
        if not isinstance(data, dict):
            raise InputError("a params file maps node names to {ros__parameters: {...}}",
                             path=path)
        for node, body in data.items():
            if not isinstance(body, dict) or not isinstance(body.get("ros__parameters"), dict):
                raise InputError(f"node {node!r} needs a 'ros__parameters' mapping", path=path,
                                 field=str(node))


# what --print-params writes where the default would not run (the model is required)
EXAMPLE = {"model": "object_naming"}


def example_params() -> str:
    """A params file with every parameter at its default and its description as a comment
    (``tcg-bt ros --print-params``), ``model`` set to a shipped model so that it runs as it
    is: ``tcg-bt ros --ros-args --params-file FILE``."""
    import json
    import textwrap
    lines = ["# tcg-bt ros parameters, each at its default (tcg-bt ros --print-params).",
             "# Run: tcg-bt ros --ros-args --params-file THIS_FILE (a -p NAME:=VALUE after it "
             "wins)",
             "/**:                    # every node; or its full name, such as /nao/tcg",
             "  ros__parameters:"]
    for name, (default, doc) in PARAMETERS.items():
        lines += [f"    # {line}" for line in textwrap.wrap(doc, 84)]
        lines.append(f"    {name}: {json.dumps(EXAMPLE.get(name, default))}")
    return "\n".join(lines) + "\n"


class _PrintParams(argparse.Action):
    """--print-params: write `example_params` to stdout and exit 0 (like --version)."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        import sys
        sys.stdout.write(example_params())
        parser.exit()


def epilog() -> str:
    return "parameters (--ros-args -p NAME:=VALUE):\n" + "\n".join(
        f"  {k:<20} {v[1]} (default {v[0]!r})" for k, v in PARAMETERS.items())


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="tcg-bt ros", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Run a learned TCG tree as a ROS 2 node.", epilog=epilog())
    add_arguments(p)
    return p


def add_arguments(p: argparse.ArgumentParser) -> None:
    from .. import __version__
    p.add_argument("--version", action="version", version=f"tcg-bt {__version__}")
    p.add_argument("--print-params", action=_PrintParams,
                   help="write a params file with every parameter at its default and exit")
    p.add_argument("--model", help="model file or a shipped model's name: "
                                   f"{', '.join(shipped_models())} (parameter model)")
    p.add_argument("--tree", help="tree name (parameter tree, default tcg)")
    p.add_argument("--tick-hz", type=float, help="tick rate (parameter tick_hz, default 10)")
    p.add_argument("--lifecycle", action="store_true",
                   help="run as a managed (lifecycle) node: configure, activate, deactivate, "
                        "cleanup through ~/change_state")


def overrides_of(args) -> dict:
    """Command-line options as parameter values (they win over --ros-args -p)."""
    return {k: v for k, v in (("model", args.model), ("tree", args.tree),
                              ("tick_hz", args.tick_hz)) if v is not None}


def split_argv(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    argv = list(argv)
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        return argv[:i], argv[i:]
    return argv, []

