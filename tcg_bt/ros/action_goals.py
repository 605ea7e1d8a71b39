"""Which action goal each robot action sends: the goals map of ``executor:=action``.

Which server, type and goal each action uses comes from a goals map, usually a
YAML file (`load_goals`)::

    default: {server: /nao/skill, type: test_msgs/action/Fibonacci, goal: {order: 1}}
    COMMAND: {goal: {order: 3}}
    PROMPT: {server: /nao/say, type: my_msgs/action/Say, goal: {text: "{phrase}"}}

Every action may override ``server``, ``type`` and ``goal`` of ``default``. Types are
imported when the file is loaded, from their ``pkg/action/Type`` names. String goal
fields are templates over the robot leaf's command: ``{label}``, ``{phrase}``,
``{gesture}``, ``{motion}``. Every goal is built once at load time, so an unknown
type, a field the type lacks, a value of the wrong type or an unknown placeholder
is an `InputError` naming the file and the field, before any session. The goals are
sent by `tcg_bt.ros.action_executor.ActionExecutor`.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from ..errors import InputError
from .parameters import TOPIC

PLACEHOLDERS = ("label", "phrase", "gesture", "motion")
MAX_GOALS_FILE = 1 << 20


@dataclass(frozen=True)
class GoalSpec:
    """One action's server, type (``pkg/action/Type``) and goal template."""

    server: str
    type: str
    goal: Mapping[str, Any] = field(default_factory=dict)


def import_action_type(name: str, path: str | None = None, where: str = "type"):
    """The action class of ``pkg/action/Type``; `InputError` when it cannot be imported."""
    parts = name.split("/") if isinstance(name, str) else []
    if len(parts) != 3 or parts[1] != "action" or not all(p.isidentifier() for p in parts[::2]):
        raise InputError(f"an action type is pkg/action/Type, got {name!r}", path=path, field=where)
    try:
        module = importlib.import_module(f"{parts[0]}.action")
    except ImportError as exc:
        raise InputError(f"cannot import action type {name}: {exc} (is the package installed?)",
                         path=path, field=where) from None
    cls = getattr(module, parts[2], None)
    if cls is None or not hasattr(cls, "Goal"):
        raise InputError(f"cannot import action type {name}: {parts[0]}.action has no action "
                         f"{parts[2]}", path=path, field=where)
    return cls


class _Values(dict):
    def __missing__(self, key: str) -> str:
        raise KeyError(key)


def _fill(template: Any, values: Mapping[str, str]) -> Any:
    if isinstance(template, str):
        return template.format_map(_Values(values))
    if isinstance(template, list):
        return [_fill(v, values) for v in template]
    return template


_INTS = {"byte", "char", "octet", "int8", "uint8", "int16", "uint16", "int32", "uint32",
         "int64", "uint64"}
_FLOATS = {"float", "double", "float32", "float64", "long double"}


def _typed(kind: str, value: Any) -> Any:
    """`value` checked against a rosidl field type (the generated setters check nothing
    unless ROS_PYTHON_CHECK_FIELDS is set): a ValueError when it does not fit."""
    base = kind
    if base.startswith("sequence<") or "[" in base:
        if not isinstance(value, list):
            raise ValueError(f"expected a list for {kind}")
        base = base[len("sequence<"):].split(",")[0].rstrip(">") if base.startswith("sequence<") \
            else base.split("[")[0]
        return [_typed(base, v) for v in value]
    if base in _INTS:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"expected an integer for {kind}")
    elif base in _FLOATS:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"expected a number for {kind}")
        value = float(value)
    elif base == "boolean":
        if not isinstance(value, bool):
            raise ValueError(f"expected true or false for {kind}")
    elif base.startswith("string") or base.startswith("wstring"):
        if not isinstance(value, str):
            raise ValueError(f"expected a string for {kind}")
    else:
        raise ValueError(f"{kind} is a message: give a map of its fields")
    return value


def _set_fields(msg, goal: Mapping[str, Any], values: Mapping[str, str], where: str) -> None:
    fields = msg.get_fields_and_field_types()
    for key, template in goal.items():
        name = f"{where}.{key}"
        if key not in fields:
            raise InputError(f"{type(msg).__name__} has no field {key!r} (fields: "
                             f"{', '.join(fields) or 'none'})", field=name)
        if isinstance(template, Mapping):
            _set_fields(getattr(msg, key), template, values, name)
            continue
        try:
            setattr(msg, key, _typed(fields[key], _fill(template, values)))
        except KeyError as exc:
            raise InputError(f"unknown placeholder {{{exc.args[0]}}} (known: "
                             f"{', '.join('{' + p + '}' for p in PLACEHOLDERS)})",
                             field=name) from None
        except (AssertionError, TypeError, ValueError, IndexError) as exc:
            raise InputError(f"value {template!r} does not fit {fields[key]}: {exc}",
                             field=name) from None


def goal_message(action_type, spec: GoalSpec, command: Any):
    """The goal for one command: the template filled from the command's label, phrase,
    gesture and motion (missing ones are empty)."""
    values = {"label": command.action, **{k: getattr(command, k, None) or ""
                                          for k in PLACEHOLDERS[1:]}}
    goal = action_type.Goal()
    _set_fields(goal, spec.goal, values, f"{command.action}.goal")
    return goal


def load_goals(source: str | Path | Mapping, actions) -> dict[str, GoalSpec]:
    """The goal of each action in `actions` from a YAML file (or an already read mapping):
    ``default`` plus per-action overrides; `InputError` naming the file and field."""
    path = None
    if isinstance(source, Mapping):
        data = source
    else:
        path = str(source)
        # tcg_bt.files: a regular UTF-8 file (never a FIFO), YAML with alias and digit limits
        from ..files import check_regular, read_text
        from ..yaml_reading import load_yaml
        if check_regular(path, "action goals").st_size > MAX_GOALS_FILE:
            raise InputError(f"action goals file larger than {MAX_GOALS_FILE} bytes", path=path)
        data = load_yaml(read_text(path, "action goals"), path)
    if not isinstance(data, Mapping):
        raise InputError("action goals map robot actions (and default) to {server, type, goal}",
                         path=path)
    actions = list(actions)
    unknown = [k for k in data if k != "default" and k not in actions]
    if unknown:
        raise InputError(f"not an action of the model: {unknown[0]!r} (actions: "
                         f"{', '.join(actions)})", path=path, field=str(unknown[0]))
    for key, entry in data.items():
        if not isinstance(entry, Mapping) or set(entry) - {"server", "type", "goal"}:
            raise InputError("each entry is a map with server, type and goal (only)", path=path,
                             field=str(key))
        if "goal" in entry and not isinstance(entry["goal"], Mapping):
            raise InputError("goal must be a map of goal fields", path=path, field=f"{key}.goal")
    default = data.get("default", {})
    out: dict[str, GoalSpec] = {}
    types: dict[str, Any] = {}
    from ..bt.actions import Command
    for label in actions:
        entry = {**default, **data.get(label, {})}
        for need in ("server", "type"):
            if not isinstance(entry.get(need), str) or not entry[need]:
                raise InputError(f"no {need} for {label} (give it there or in default)",
                                 path=path, field=f"{label}.{need}")
        if not TOPIC.fullmatch(entry["server"]):
            where = label if "server" in data.get(label, {}) else "default"
            raise InputError(f"an action server's name is a ROS name such as /nao/say, got "
                             f"{entry['server'][:80]!r}", path=path, field=f"{where}.server")
        spec = GoalSpec(entry["server"], entry["type"], dict(entry.get("goal") or {}))
        if spec.type not in types:
            where = f"{label if 'type' in data.get(label, {}) else 'default'}.type"
            types[spec.type] = import_action_type(spec.type, path, where)
        try:
            goal_message(types[spec.type], spec,
                         Command(label, "robot", phrase="p", gesture="g", motion="m"))
        except InputError as exc:     # named where the goal is written: the action or default
            where = exc.field or ""
            top = where.split(".")[2] if where.count(".") >= 2 else None
            if top is not None and top not in (data.get(label, {}).get("goal") or {}):
                where = "default" + where[len(label):]
            raise InputError(exc.reason, path=path, field=where) from None
        out[label] = spec
    return out


