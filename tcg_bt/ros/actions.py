"""Robot actions as ROS 2 action goals: how robot skills are served in ROS 2.

`ActionExecutor` is a `tcg_bt.bt.Executor` that sends one goal per selected robot
action to an action server (the way py_trees_ros' action clients and Nav2's BT
nodes talk to skills) and never blocks the tick:

- the goal's successful result is the action's end (`ended_at` is when it came);
- a rejected, aborted or canceled goal fails the action (`reason` says which);
- a server that is not available within `server_timeout` s when the goal is due
  fails the action with a reason naming the server (sessions never wait for
  servers to start);
- no result within the action timeout (counted from the goal's sending) cancels the
  goal and fails the action;
- a preempted, halted or shut-down action (`cancel`) cancels its goal;
- feedback is logged (at most twice a second per action) and kept in
  `last_feedback`.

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
is an `InputError` naming the file and the field, before any session.

From a Python tree or program, with any rclpy node::

    goals = load_goals("skills.yaml", model.actions)
    robot = ActionExecutor(node, goals)
    leaf = NaoAction("COMMAND", clock=RosClock(node), executor=robot, model=model)
"""
from __future__ import annotations

import importlib
import string
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

from py_trees.common import Status

from ..errors import InputError
from .executor import RosClock

PLACEHOLDERS = ("label", "phrase", "gesture", "motion")
MAX_GOALS_FILE = 1 << 20
FEEDBACK_PERIOD = 0.5          # s between two feedback log lines of one action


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
        from ..files import check_regular, load_yaml, read_text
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


class ActionExecutor:
    """A `tcg_bt.bt.Executor` sending one action goal per robot action (see the module doc).

    `goals` maps each action label to a `GoalSpec` (`load_goals`). `timeout_for(command)`
    (or a number) gives the seconds within which a result must come; `server_timeout`
    how long a goal waits for its server. `on_done` is called when a result (or a
    rejection) arrives, so the caller can tick at once.
    """

    def __init__(self, node, goals: Mapping[str, GoalSpec], clock=None,
                 server_timeout: float = 5.0,
                 timeout_for: Callable[[Any], float] | float = 60.0,
                 on_done: Callable[[], None] | None = None) -> None:
        from rclpy.action import ActionClient
        self.node, self.goals = node, dict(goals)
        self.clock = clock or RosClock(node)
        self.server_timeout = float(server_timeout)
        self.timeout_for = timeout_for if callable(timeout_for) else (lambda _c, t=timeout_for: t)
        self.on_done = on_done
        self.types = {s.type: import_action_type(s.type) for s in self.goals.values()}
        self.clients = {}      # (server, type) -> ActionClient, made now so discovery starts now
        for s in self.goals.values():
            if (s.server, s.type) not in self.clients:
                self.clients[(s.server, s.type)] = ActionClient(node, self.types[s.type], s.server)
        self._seen_ready: set[tuple[str, str]] = set()
        self.label: str | None = None
        self.result: Status | None = None
        self.reason: str | None = None
        self.ended_at: float | None = None
        self.last_feedback: Any = None
        self._token = 0
        self._goal = None
        self._handle = None
        self._sent = False
        self._started_at = 0.0
        self._server_deadline = self._deadline = self._timeout = 0.0
        self.counts = {"started": 0, "succeeded": 0, "failed": 0, "rejected": 0, "aborted": 0,
                       "canceled": 0, "no_server": 0, "timeouts": 0, "cancelled": 0}

    # --- what the node asks ------------------------------------------------------------------
    @property
    def pending(self) -> float | None:
        """When the running action times out (server or result), for the node's scheduling."""
        if self.label is None or self.result is not None:
            return None
        return self._deadline if self._sent else self._server_deadline

    def servers(self) -> dict[str, bool]:
        """Each server: whether it is available now."""
        return {server: client.server_is_ready() for (server, _t), client in self.clients.items()}

    def servers_gone(self) -> list[str]:
        """Servers that were available once and are not now."""
        out = []
        for key, client in self.clients.items():
            if client.server_is_ready():
                self._seen_ready.add(key)
            elif key in self._seen_ready:
                out.append(key[0])
        return out

    def health(self) -> dict[str, str]:
        return {**{f"server {s}": "available" if ok else "not available"
                   for s, ok in self.servers().items()},
                **{f"actions_{k}": str(v) for k, v in self.counts.items()}}

    def destroy(self) -> None:
        """Release the action clients (a lifecycle cleanup)."""
        for client in self.clients.values():
            client.destroy()
        self.clients.clear()

    # --- the executor protocol ---------------------------------------------------------------
    def start(self, command, now: float) -> None:
        spec = self.goals.get(command.action)
        self._token += 1
        self.label, self.result, self.reason, self.ended_at = command.action, None, None, None
        self._goal = self._handle = None
        self._sent = False
        self._started_at = now
        self.counts["started"] += 1
        if spec is None:
            self._finish(Status.FAILURE, f"no action goal for {command.action}", now)
            return
        self._spec = spec
        try:
            self._goal = goal_message(self.types[spec.type], spec, command)
        except InputError as exc:     # checked at load time; a command field of another type
            self._finish(Status.FAILURE, f"cannot build the goal of {command.action}: {exc}", now)
            return
        self._server_deadline = now + self.server_timeout
        self._timeout = float(self.timeout_for(command))
        self._try_send(now)

    def poll(self, now: float) -> Status:
        if self.label is None:
            return Status.FAILURE
        if self.result is None and not self._sent:
            self._try_send(now)
        if self.result is None:
            if not self._sent and now >= self._server_deadline:
                self.counts["no_server"] += 1
                self._finish(Status.FAILURE, f"action server {self._spec.server} not available "
                                             f"within {self.server_timeout:g} s", now)
            elif self._sent and now >= self._deadline:
                self.counts["timeouts"] += 1
                self._cancel_goal()
                self._token += 1      # a goal accepted from now on is canceled at once
                self._finish(Status.FAILURE, f"no result from {self._spec.server} for "
                                             f"{self.label} within {self._timeout:.2f} s: goal "
                                             "canceled", now)
        return self.result or Status.RUNNING

    def cancel(self, now: float) -> None:
        """The tree stopped the action: cancel its goal (now, or as soon as it is accepted)."""
        if self.label is not None and self.result is None:
            self.counts["cancelled"] += 1
            self._cancel_goal()
        self._token += 1          # late callbacks of this goal are ignored
        self.label = None

    # --- internals ----------------------------------------------------------------------------
    def _client(self):
        return self.clients[(self._spec.server, self._spec.type)]

    def _try_send(self, now: float) -> None:
        client = self._client()
        if not client.server_is_ready():
            return
        self._sent = True
        self._deadline = now + self._timeout
        token, label = self._token, self.label
        future = client.send_goal_async(
            self._goal, feedback_callback=lambda fb: self._on_feedback(token, label, fb))
        future.add_done_callback(lambda f: self._on_goal(token, f))

    def _on_goal(self, token: int, future) -> None:
        try:
            handle = future.result()
        except Exception as exc:      # noqa: BLE001 - a broken server must not raise in spin
            if token == self._token:
                self._finish(Status.FAILURE, f"sending the goal to {self._spec.server} failed: "
                                             f"{exc}", self.clock.now(), notify=True)
            return
        if token != self._token:      # stopped before the server answered: cancel it now
            if handle is not None and handle.accepted:
                handle.cancel_goal_async()
            return
        if handle is None or not handle.accepted:
            self.counts["rejected"] += 1
            self._finish(Status.FAILURE, f"goal for {self.label} rejected by {self._spec.server}",
                         self.clock.now(), notify=True)
            return
        self._handle = handle
        handle.get_result_async().add_done_callback(lambda f: self._on_result(token, f))

    def _on_result(self, token: int, future) -> None:
        if token != self._token or self.result is not None:
            return
        from action_msgs.msg import GoalStatus
        try:
            status = future.result().status
        except Exception as exc:      # noqa: BLE001
            self._finish(Status.FAILURE, f"no result from {self._spec.server}: {exc}",
                         self.clock.now(), notify=True)
            return
        now = max(self.clock.now(), self._started_at)
        if status == GoalStatus.STATUS_SUCCEEDED:
            self.counts["succeeded"] += 1
            self._finish(Status.SUCCESS, None, now, notify=True)
        else:
            kind = {GoalStatus.STATUS_ABORTED: "aborted",
                    GoalStatus.STATUS_CANCELED: "canceled"}.get(status, f"ended with status {status}")
            if kind in self.counts:
                self.counts[kind] += 1
            self._finish(Status.FAILURE, f"goal for {self.label} {kind} by {self._spec.server}",
                         now, notify=True)

    def _on_feedback(self, token: int, label: str, feedback) -> None:
        if token != self._token:
            return
        self.last_feedback = feedback.feedback
        self.node.get_logger().info(f"{label} feedback from {self._spec.server}: "
                                    f"{_short(feedback.feedback)}",
                                    throttle_duration_sec=FEEDBACK_PERIOD)

    def _cancel_goal(self) -> None:
        if self._handle is not None:
            self._handle.cancel_goal_async()
            self._handle = None

    def _finish(self, status: Status, reason: str | None, now: float, notify: bool = False) -> None:
        self.result, self.reason, self.ended_at = status, reason, now
        if status == Status.FAILURE:
            self.counts["failed"] += 1
            self.node.get_logger().error(f"{reason}: the action failed")
        if notify and self.on_done is not None:
            self.on_done()


def _short(msg: Any, n: int = 200) -> str:
    text = str(msg)
    return text if len(text) <= n else text[:n] + "..."
