"""`tcg-bt ros-ctl COMMAND [--node NAME]`: drive a running node from the shell (rclpy clients).

There is no ``ros2`` command in a wheels-only install, so this calls the node's services:

- ``start``, ``stop``: ``NODE/start`` and ``NODE/stop`` (`std_srvs/Trigger`);
- ``state``: ``NODE/get_state`` (`lifecycle_msgs/GetState`, a ``--lifecycle`` node), printed;
- ``configure``, ``activate``, ``deactivate``, ``cleanup``, ``shutdown``:
  ``NODE/change_state`` (`lifecycle_msgs/ChangeState`) with the transition's label (for
  shutdown: the one valid from the current state).

It prints the reply (``success: message``) and exits 0 when the node answered with
success, 1 when it answered with failure or did not answer within ``--timeout`` s (the
service is not there: the message names it), 2 for bad input. ``--node`` is the node's
full name, ``/tcg`` by default (``/nao/tcg`` for ``-r __ns:=/nao``). Use the node's
``ROS_DOMAIN_ID`` (and ``ROS_AUTOMATIC_DISCOVERY_RANGE``).
"""
from __future__ import annotations

import os
import re
import sys
import time

from ..errors import InputError

TRIGGERS = ("start", "stop")
TRANSITIONS = ("configure", "activate", "deactivate", "cleanup", "shutdown")
COMMANDS = (*TRIGGERS, "state", *TRANSITIONS)
MAX_TIMEOUT = 3600.0


_FULL_NAME = re.compile(r"(/[A-Za-z_][A-Za-z0-9_]*)+")


def _node_name(name: str) -> str:
    """A node's full name as ROS spells it (each part a letter or _ then letters, digits and
    _): anything else would make rclpy raise when the client is made."""
    name = name.strip()
    if len(name) > 255 or not _FULL_NAME.fullmatch(name):
        raise InputError(f"a node's full name such as /nao/tcg, got {name[:80]!r}",
                         field="--node")
    return name


def run_ctl(command: str, node: str = "/tcg", timeout: float = 10.0, out=None) -> int:
    out = out or sys.stdout
    if command not in COMMANDS:
        raise InputError(f"one of {', '.join(COMMANDS)}, got {command!r}", field="COMMAND")
    if not 0 < timeout <= MAX_TIMEOUT:        # also NaN
        raise InputError(f"must be a number of seconds in (0, {MAX_TIMEOUT:g}], got {timeout}",
                         field="--timeout")
    node = _node_name(node)
    try:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
    except ImportError as exc:
        raise InputError(f"needs rclpy ({exc}): pip install 'tcg-bt[ros]'") from None
    context = rclpy.Context()
    rclpy.init(args=[], context=context)
    try:
        me = rclpy.create_node(f"tcg_bt_ctl_{os.getpid()}", context=context,
                               start_parameter_services=False)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(me)
        try:
            return _call(me, executor, command, node, timeout, out)
        finally:
            executor.shutdown()
            me.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def _wait(executor, done, deadline: float) -> bool:
    while not done():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.02)
    return True


def _service(me, executor, srv_type, name: str, request, deadline: float, out):
    client = me.create_client(srv_type, name)
    try:
        if not _wait(executor, client.service_is_ready, deadline):
            print(f"tcg-bt ros-ctl: no service {name} (is the node running, in this "
                  f"ROS_DOMAIN_ID?)", file=sys.stderr)
            return None
        future = client.call_async(request)
        if not _wait(executor, future.done, deadline):
            print(f"tcg-bt ros-ctl: {name} did not answer in time", file=sys.stderr)
            return None
        return future.result()
    finally:
        me.destroy_client(client)


def _call(me, executor, command: str, node: str, timeout: float, out) -> int:
    deadline = time.monotonic() + timeout
    if command in TRIGGERS:
        from std_srvs.srv import Trigger
        reply = _service(me, executor, Trigger, f"{node}/{command}", Trigger.Request(),
                         deadline, out)
        if reply is None:
            return 1
        print(f"{'success' if reply.success else 'failure'}: {reply.message}", file=out)
        return 0 if reply.success else 1
    from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState
    if command == "state":
        reply = _service(me, executor, GetState, f"{node}/get_state", GetState.Request(),
                         deadline, out)
        if reply is None:
            return 1
        print(f"{reply.current_state.label} ({reply.current_state.id})", file=out)
        return 0
    label = command
    if command == "shutdown":        # the transition is named after the state it leaves
        reply = _service(me, executor, GetAvailableTransitions,
                         f"{node}/get_available_transitions",
                         GetAvailableTransitions.Request(), deadline, out)
        if reply is None:
            return 1
        shutdowns = [t.transition.label for t in reply.available_transitions
                     if t.transition.label.endswith("shutdown")]
        if not shutdowns:
            print("failure: no shutdown transition from the current state", file=out)
            return 1
        label = shutdowns[0]
    request = ChangeState.Request()
    request.transition.label = label
    reply = _service(me, executor, ChangeState, f"{node}/change_state", request, deadline, out)
    if reply is None:
        return 1
    print(f"{'success' if reply.success else 'failure'}: {label}", file=out)
    return 0 if reply.success else 1


def add_arguments(s) -> None:
    s.add_argument("ctl_command", metavar="COMMAND", choices=COMMANDS,
                   help=" | ".join(COMMANDS))
    s.add_argument("--node", default="/tcg", help="the node's full name (default /tcg; "
                                                  "/nao/tcg for -r __ns:=/nao)")
    s.add_argument("--timeout", type=float, default=10.0,
                   help="s to wait for the service and its answer (default 10)")


def main(args) -> int:
    return run_ctl(args.ctl_command, args.node, args.timeout)
