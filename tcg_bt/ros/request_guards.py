"""What rclpy lets a client on the domain do to a node, guarded: nothing a request sends ends it.

rclpy 7.1.6 leaves these open (each was found by trying, issue 23):

- a ``/clock`` message with a negative time (``sec: -1``) makes `rclpy.time.Time` raise
  ValueError inside rclpy's own subscription callback, which ends the process: `guard_clock`
  wraps that callback, and such a message is ignored with a (rate-limited) warning;
- ``~/set_parameters`` with an empty name creates a parameter named "" of any type (rclpy
  checks declared names only when the name is not empty): `refuse_undeclared` refuses every
  name the node never declared, with the reason;
- two nodes of one name and namespace both command one driver and answer one ``~/start``:
  `namesakes_warned` tells, once.

The lifecycle transitions are guarded in `tcg_bt.ros.lifecycle_node`.
"""
from __future__ import annotations


def guard_clock(node, warnings) -> None:
    """Ignore (and warn about) a ``/clock`` message rclpy cannot take, now and for a later
    ``use_sim_time``: `node`'s time source callback is wrapped."""
    source = getattr(node, "_time_source", None)
    if source is None:
        return
    take = source.clock_callback

    def guarded(msg) -> None:
        try:
            take(msg)
        except (ValueError, OverflowError, TypeError) as exc:
            warnings.warn("clock", f"ignored /clock message {msg.clock.sec} s "
                                   f"{msg.clock.nanosec} ns: {exc}")
    source.clock_callback = guarded
    sub = getattr(source, "_clock_sub", None)
    if sub is not None:
        sub.callback = guarded


def refuse_undeclared(node, parameters, warnings):
    """An on-set-parameters callback: refuse a name `node` never declared (the node's own
    parameters are read-only, rclpy refuses them; ``use_sim_time`` is rclpy's)."""
    from rcl_interfaces.msg import SetParametersResult
    bad = [p.name for p in parameters if not p.name or not node.has_parameter(p.name)]
    if bad:
        reason = f"no such parameter {bad[0]!r:.80} (tcg-bt ros --help lists the parameters)"
        warnings.warn("parameters", f"refused to set parameters: {reason}")
        return SetParametersResult(successful=False, reason=reason)
    return SetParametersResult(successful=True)


def namesakes_warned(node) -> bool:
    """Whether another node on the graph has `node`'s name and namespace; when it has, a
    warning says so (call it until it returns True: then once more is not needed)."""
    try:
        me = (node.get_name(), node.get_namespace())
        n = sum(1 for entry in node.get_node_names_and_namespaces() if tuple(entry) == me)
    except Exception:           # noqa: BLE001 - the graph is not there (shutting down)
        return False
    if n > 1:
        full = me[1].rstrip("/") + "/" + me[0]
        node.get_logger().warning(f"{n} nodes are named {full}: they would both command one "
                                  f"driver and answer one ~/start; give each its own name "
                                  f"or namespace (--ros-args -r __node:=NAME or -r __ns:=NS)")
    return n > 1
