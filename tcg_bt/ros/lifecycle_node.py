"""`TCGLifecycleNode`: the node as a managed (lifecycle) node, ``tcg-bt ros --lifecycle``.

It starts unconfigured; ``~/change_state`` configure loads the model and tree, activate starts
ticking, deactivate stops the session and its action, cleanup releases them, shutdown ends the
process (exit 0). The wiring is `tcg_bt.ros.node.TCGNodeMixin`'s, as for `TCGNode`.

``~/change_state`` is guarded: rclpy 7.1.6 lets rcl raise "Transition is not registered" for a
transition that is not valid in the current state, which would end the process, so any client
on the domain could kill the node. Here such a request (an unknown id or label, a transition of
another state) is answered with success false and a warning naming the valid ones, and the
state does not change.
"""
from __future__ import annotations

from typing import Any

import rclpy.lifecycle
from rclpy.parameter import Parameter

from ..errors import TCGError
from .node import TCGNodeMixin


class TCGLifecycleNode(TCGNodeMixin, rclpy.lifecycle.LifecycleNode):
    """The node as a managed node (``--lifecycle``): see the module doc. `overrides` are
    parameter values (they win over ``--ros-args -p``); other keyword arguments go to
    `rclpy.lifecycle.LifecycleNode`."""

    def __init__(self, node_name: str = "tcg", overrides: dict | None = None, **kwargs: Any):
        super().__init__(node_name, parameter_overrides=[
            Parameter(k, value=v) for k, v in (overrides or {}).items()], **kwargs)
        try:
            self._tcg_init()
        except BaseException:
            self.destroy_node()
            raise
        service = getattr(self, "_service_change_state", None)
        if service is not None:       # rclpy's handler raises for a transition not valid now
            self._rclpy_change_state, service.callback = service.callback, self._on_change_state

    def _on_change_state(self, request, response):
        """``~/change_state``, guarded (see the module doc)."""
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        sm = self._state_machine
        state = sm.current_state[1]
        valid = {t[0]: t[1] for t in sm.available_transitions}
        tid, label = request.transition.id, request.transition.label
        wanted = label or str(tid)
        if label:
            tid = next((i for i, lab in valid.items() if lab == label), None)
        if tid not in valid:
            self.get_logger().warning(
                f"refused lifecycle transition {wanted!r:.80}: not valid from state {state!r} "
                f"(valid: {', '.join(f'{lab} ({i})' for i, lab in valid.items()) or 'none'})")
            response.success = False
            return response
        request.transition.id, request.transition.label = tid, ""
        try:
            return self._rclpy_change_state(request, response)
        except (_rclpy.RCLError, RuntimeError) as exc:     # never let a request end the node
            self.get_logger().error(f"lifecycle transition {wanted!r} from state {state!r} "
                                    f"failed: {exc}")
            response.success = False
            return response

    def _transition(self, name: str, fn) -> Any:
        from rclpy.lifecycle import TransitionCallbackReturn
        try:
            fn()
        except (TCGError, ValueError) as exc:
            self.get_logger().error(f"{name} failed: {exc}")
            return TransitionCallbackReturn.FAILURE
        self.get_logger().info(f"{name}: {self.state()}")
        return TransitionCallbackReturn.SUCCESS

    def on_configure(self, state):
        return self._transition("configure", self.configure)

    def on_activate(self, state):
        super().on_activate(state)
        return self._transition("activate", self.activate)

    def on_deactivate(self, state):
        super().on_deactivate(state)
        return self._transition("deactivate", self.deactivate)

    def on_cleanup(self, state):
        return self._transition("cleanup", self.cleanup)

    def on_shutdown(self, state):
        def shutdown() -> None:
            if self.configured:
                self.cleanup()
            self.book.finished = True
        return self._transition("shutdown", shutdown)


__all__ = ["TCGLifecycleNode"]
