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

Which server, type and goal each action uses is a goals map (`tcg_bt.ros.action_goals`).
From a Python tree or program, with any rclpy node::

    goals = load_goals("skills.yaml", model.actions)
    robot = ActionExecutor(node, goals)
    leaf = NaoAction("COMMAND", clock=RosClock(node), executor=robot, model=model)
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

from py_trees.common import Status

from ..errors import InputError
from .action_goals import GoalSpec, goal_message, import_action_type
from .executor import RosClock

FEEDBACK_PERIOD = 0.5          # s between two feedback log lines of one action
CANCEL_RETRY = 1.0             # s (ROS time) before an unanswered cancel is asked again


@dataclass
class _Ending:
    """A goal this executor gave up on (stopped, timed out, unanswered) that its server has
    not finished yet: no other goal goes to that server until it ends or `cancel_timeout`
    passes."""

    label: str
    token: int
    since: float                 # ROS time the goal was given up
    handle: Any = None           # None until the server answers the goal request
    refused: bool = False        # the server refused to cancel it
    reported: bool = False       # the action that waited for it failed
    lost: bool = False           # the server went away meanwhile (its goals with it)
    asked: float | None = None   # ROS time its cancel was last requested
    answered: bool = False       # the server answered that cancel
    restart: bool = False        # canceled because the server restarted (`_check_restart`)


class ActionExecutor:
    """A `tcg_bt.bt.Executor` sending one action goal per robot action (see the module doc).

    `goals` maps each action label to a `GoalSpec` (`load_goals`). `timeout_for(command)`
    (or a number) gives the seconds within which a result must come; `server_timeout`
    how long a goal waits for its server, and for the server to answer the goal request.
    **One goal at a time per server**: a goal that was canceled (stopped, preempted, timed
    out) keeps its server until its result comes or the cancel is answered as done; the
    next goal for that server waits for it, at most `cancel_timeout` s after the cancel;
    past that the action fails with a reason naming the server, and so does every goal
    for that server until the old goal ends. A refused cancel is logged as an error and
    reported by `problems`. **A restarted server** (a new instance under the same name,
    told by its status topic's publisher) has lost its old goals: the goal it was ending
    no longer blocks it, and a running goal sent to the old instance fails at once with a
    reason saying so; the next goal goes to the new instance. `on_done` is called when a
    result (or a rejection) arrives, and when a server becomes free, so the caller can
    tick at once. A cancel request that gets no answer within `CANCEL_RETRY` s (sent before
    the server's cancel service was matched) is sent again while a goal waits for it.
    """

    def __init__(self, node, goals: Mapping[str, GoalSpec], clock=None,
                 server_timeout: float = 5.0,
                 timeout_for: Callable[[Any], float] | float = 60.0,
                 on_done: Callable[[], None] | None = None,
                 cancel_timeout: float = 5.0) -> None:
        from rclpy.action import ActionClient
        self.node, self.goals = node, dict(goals)
        self.clock = clock or RosClock(node)
        self.server_timeout = float(server_timeout)
        self.cancel_timeout = float(cancel_timeout)
        self.timeout_for = timeout_for if callable(timeout_for) else (lambda _c, t=timeout_for: t)
        self.on_done = on_done
        self.types = {s.type: import_action_type(s.type) for s in self.goals.values()}
        self.clients = {}      # (server, type) -> ActionClient, made now so discovery starts now
        for s in self.goals.values():
            if (s.server, s.type) not in self.clients:
                self.clients[(s.server, s.type)] = ActionClient(node, self.types[s.type], s.server)
        self._seen_ready: set[tuple[str, str]] = set()
        self.ending: dict[tuple[str, str], _Ending] = {}     # server -> the goal it still ends
        self._instances: dict[tuple[str, str], set[bytes]] = {}   # server -> its status GIDs
        self.label: str | None = None
        self.result: Status | None = None
        self.reason: str | None = None
        self.ended_at: float | None = None
        self.last_feedback: Any = None
        self._token = 0
        self._goal = None
        self._handle = None
        self._sent = self._acked = False
        self._key: tuple[str, str] | None = None
        self._started_at = 0.0
        self._server_deadline = self._deadline = self._ack_deadline = self._timeout = 0.0
        self.counts = {"started": 0, "succeeded": 0, "failed": 0, "rejected": 0, "aborted": 0,
                       "canceled": 0, "no_server": 0, "timeouts": 0, "cancelled": 0,
                       "unanswered": 0, "cancel_refused": 0, "cancel_waits": 0,
                       "cancel_timeouts": 0, "restarts": 0, "cancel_retries": 0}

    # --- what the node asks ------------------------------------------------------------------
    @property
    def pending(self) -> float | None:
        """When the running action times out (server, answer, result, a previous goal's
        cancel), for the node's scheduling."""
        if self.label is None or self.result is not None:
            return None
        if self._sent:
            return self._deadline if self._acked else min(self._deadline, self._ack_deadline)
        ending = self.ending.get(self._key)
        if ending is not None:
            return min(self._server_deadline, ending.since + self.cancel_timeout)
        return self._server_deadline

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

    def problems(self, now: float | None = None) -> tuple[list[str], list[str]]:
        """(errors, warnings) for /diagnostics: a server still running a goal past
        `cancel_timeout` after its cancel (no goal is sent to it), a refused cancel."""
        now = self.clock.now() if now is None else now
        errors, warnings = [], []
        for (server, _t), e in self.ending.items():
            late = now - e.since >= self.cancel_timeout
            what = (f"action server {server} {'refused to cancel' if e.refused else 'has not ended'}"
                    f" the goal of {e.label}")
            if late:
                errors.append(f"{what} {now - e.since:.0f} s after its cancel (cancel_timeout "
                              f"{self.cancel_timeout:g} s): no goal is sent to it")
            elif e.refused:
                warnings.append(what)
        return errors, warnings

    def health(self) -> dict[str, str]:
        return {**{f"server {s}": "available" if ok else "not available"
                   for s, ok in self.servers().items()},
                **{f"server {k[0]} ending": e.label for k, e in self.ending.items()},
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
        self._sent = self._acked = False
        self._started_at = now
        self.counts["started"] += 1
        if spec is None:
            self._key = None
            self._finish(Status.FAILURE, f"no action goal for {command.action}", now)
            return
        self._spec, self._key = spec, (spec.server, spec.type)
        if self._key not in self.clients:     # destroyed (a lifecycle cleanup): no client
            self._key = None
            self._finish(Status.FAILURE, f"no action client for {command.action}: the "
                                         "executor was destroyed", now)
            return
        try:
            self._goal = goal_message(self.types[spec.type], spec, command)
        except InputError as exc:     # checked at load time; a command field of another type
            self._finish(Status.FAILURE, f"cannot build the goal of {command.action}: {exc}", now)
            return
        self._server_deadline = now + self.server_timeout
        self._timeout = float(self.timeout_for(command))
        self._check_restart(now)
        if self._key in self.ending:
            self.counts["cancel_waits"] += 1
            e = self.ending[self._key]
            self.node.get_logger().info(
                f"{command.action} waits for the goal of {e.label} on {spec.server} to end "
                f"(canceled; at most cancel_timeout {self.cancel_timeout:g} s)")
        self._try_send(now)

    def poll(self, now: float) -> Status:
        if self.label is None:
            return Status.FAILURE
        if self.result is None and self._key is not None:
            self._check_restart(now)
        if self.result is None and not self._sent:
            self._try_send(now)
        if self.result is None:
            ending = self.ending.get(self._key)
            if not self._sent and ending is not None:
                if now - ending.since >= self.cancel_timeout and ending.restart \
                        and not ending.answered:
                    # no instance answered the cancel a restart asked for: the old instance
                    # is gone with its goal (a killed server's endpoints linger a while)
                    del self.ending[self._key]
                    self.node.get_logger().warning(
                        f"action server {self._spec.server} restarted and no instance answered "
                        f"the cancel of {ending.label} within cancel_timeout "
                        f"{self.cancel_timeout:g} s: that goal is taken as gone")
                    self._try_send(now)
                elif now - ending.since >= self.cancel_timeout:
                    self.counts["cancel_timeouts"] += 1
                    ending.reported = True
                    self._finish(Status.FAILURE, self._blocked(ending, now), now)
            elif not self._sent and now >= self._server_deadline:
                self.counts["no_server"] += 1
                self._finish(Status.FAILURE, f"action server {self._spec.server} not available "
                                             f"within {self.server_timeout:g} s", now)
            elif self._sent and not self._acked and now >= self._ack_deadline:
                self.counts["unanswered"] += 1
                self._give_up(now)
                self._finish(Status.FAILURE, f"action server {self._spec.server} did not answer "
                                             f"the goal of {self.label} within server_timeout "
                                             f"{self.server_timeout:g} s", now)
            elif self._sent and now >= self._deadline:
                self.counts["timeouts"] += 1
                self._give_up(now)
                self._finish(Status.FAILURE, f"no result from {self._spec.server} for "
                                             f"{self.label} within {self._timeout:.2f} s: goal "
                                             "canceled", now)
        return self.result or Status.RUNNING

    def cancel(self, now: float) -> None:
        """The tree stopped the action: cancel its goal (now, or as soon as it is accepted);
        the server takes no other goal of this executor until this one has ended."""
        if self.label is not None and self.result is None:
            self.counts["cancelled"] += 1
            if self._sent:
                self._give_up(now)
        self._token += 1          # late callbacks of this goal are ignored
        self.label = None

    # --- internals ----------------------------------------------------------------------------
    def _restarted(self, key) -> bool:
        """True when an instance of server `key` has appeared since the last look: its status
        topic has a publisher (endpoint GID) not seen before. A server killed and respawned
        at once is never seen gone (its old endpoints linger until their lease ends), and
        neither its old goals' results nor answers to their cancels will ever come."""
        try:
            topic = self.node.resolve_topic_name(key[0]) + "/_action/status"
            gids = {bytes(i.endpoint_gid) for i in self.node.get_publishers_info_by_topic(topic)}
        except Exception:      # noqa: BLE001 - a graph query must not raise in a tick
            return False
        seen = self._instances.get(key)
        self._instances[key] = gids
        return seen is not None and bool(gids - seen)

    def _check_restart(self, now: float) -> None:
        """A restarted server has lost the goals of its old instance: the running action's
        goal, sent to the old instance, fails at once (its result will never come). Its
        goals are canceled all the same, and the server stays taken until the cancel is
        answered: a new instance answers at once that it does not know them, and when the
        new publisher was not a new instance (another node publishing on the status topic,
        a second server of the same name) the old one still ends its goal, so no two goals
        ever run on it. A goal whose request was never answered has nothing to cancel: its
        server is free (should the answer still come, that goal is canceled at once)."""
        key = self._key
        if not self._restarted(key):
            return
        self.counts["restarts"] += 1
        e = self.ending.get(key)
        if e is not None and e.handle is None:
            del self.ending[key]
            self.node.get_logger().warning(
                f"action server {key[0]} restarted: the goal of {e.label} it had not ended is "
                "taken as gone")
        elif e is not None:
            self.node.get_logger().warning(
                f"action server {key[0]} restarted: asking it again to cancel the goal of "
                f"{e.label} it had not ended (a new instance does not know it)")
            e.restart = True
            self._request_cancel(key, e, now)
        if self.label is not None and self.result is None and self._sent:
            if self._acked:
                self._give_up(now)
                if key in self.ending:
                    self.ending[key].restart = True
            else:                     # never answered: no goal to cancel, nothing to wait for
                self._token += 1      # (an answer still coming is canceled at once)
            self._finish(Status.FAILURE, f"action server {key[0]} restarted while the goal of "
                                         f"{self.label} ran: the goal is lost", now)

    def _blocked(self, e: _Ending, now: float) -> str:
        why = (f"the previous goal ({e.label}) on action server {self._spec.server} has not "
               f"ended {now - e.since:.1f} s after its cancel"
               f"{' (the server refused the cancel)' if e.refused else ''}, past cancel_timeout "
               f"{self.cancel_timeout:g} s: no new goal is sent to it until it ends")
        return why

    def _try_send(self, now: float) -> None:
        client = self.clients.get(self._key)
        if client is None:                    # destroyed while the action waited
            self._finish(Status.FAILURE, f"no action client for {self.label}: the executor "
                                         "was destroyed", now)
            return
        ready = client.server_is_ready()
        e = self.ending.get(self._key)
        if e is not None:                 # one goal at a time per server
            if not ready:
                e.lost = True
            elif e.lost:                  # it went away and came back: its old goal is gone
                self.node.get_logger().warning(
                    f"action server {self._key[0]} went away and is back: the goal of "
                    f"{e.label} it had not ended is taken as gone")
                del self.ending[self._key]
            if self._key in self.ending:
                if ready and e.handle is not None and not e.answered and e.asked is not None \
                        and now - e.asked >= CANCEL_RETRY:
                    self.counts["cancel_retries"] += 1
                    self._request_cancel(self._key, e, now)
                return
        if not ready:
            return
        self._restarted(self._key)        # the instances this goal goes to
        self._sent = True
        self._deadline = now + self._timeout
        self._ack_deadline = now + self.server_timeout
        token, label, key = self._token, self.label, self._key
        future = client.send_goal_async(
            self._goal, feedback_callback=lambda fb: self._on_feedback(token, label, fb))
        future.add_done_callback(lambda f: self._on_goal(token, key, f))

    def _give_up(self, now: float) -> None:
        """The sent goal of the running action is abandoned: cancel it (now, or when the server
        answers the request) and keep its server until it has ended."""
        e = self.ending[self._key] = _Ending(self.label, self._token, now, self._handle)
        self._handle = None
        self._token += 1              # its callbacks no longer concern the running action
        if e.handle is not None:
            self._request_cancel(self._key, e, now)

    def _request_cancel(self, key, e: _Ending, now: float | None = None) -> None:
        e.asked, e.answered = self.clock.now() if now is None else now, False
        try:
            future = e.handle.cancel_goal_async()
        except Exception as exc:      # noqa: BLE001 - a broken client must not raise in a tick
            self.node.get_logger().error(f"canceling the goal of {e.label} on {key[0]} failed: "
                                         f"{exc}")
            return
        future.add_done_callback(lambda f: self._on_cancel(key, e, f))

    def _on_cancel(self, key, e: _Ending, future) -> None:
        from action_msgs.srv import CancelGoal
        try:
            response = future.result()
            code = response.return_code
            mine = bytes(list(e.handle.goal_id.uuid))
            canceling = any(bytes(list(g.goal_id.uuid)) == mine for g in response.goals_canceling)
        except Exception as exc:      # noqa: BLE001
            self.node.get_logger().error(f"no answer to the cancel of {e.label} from {key[0]}: "
                                         f"{exc}")
            return
        e.answered = True
        # rclpy's server answers a refused cancel with ERROR_NONE and without the goal
        if code == CancelGoal.Response.ERROR_REJECTED or \
                code == CancelGoal.Response.ERROR_NONE and not canceling:
            e.refused = True
            self.counts["cancel_refused"] += 1
            self.node.get_logger().error(
                f"action server {key[0]} refused to cancel the goal of {e.label}: no goal is "
                f"sent to it until that one ends (at most cancel_timeout "
                f"{self.cancel_timeout:g} s for the next action)")
        elif code in (CancelGoal.Response.ERROR_UNKNOWN_GOAL_ID,
                      CancelGoal.Response.ERROR_GOAL_TERMINATED):
            self._ended(key, e.token)           # the server runs it no longer

    def _ended(self, key, token: int) -> None:
        """The abandoned goal `token` on `key` has ended: the server is free."""
        e = self.ending.get(key)
        if e is None or e.token != token:
            return
        del self.ending[key]
        if e.reported or e.refused:
            self.node.get_logger().info(f"the goal of {e.label} on {key[0]} has ended")
        if self.label is not None and self.result is None and not self._sent \
                and self._key == key:
            now = self.clock.now()
            self._server_deadline = max(self._server_deadline, now + self.server_timeout)
            if self.on_done is not None:
                self.on_done()        # the waiting goal can go now

    def _on_goal(self, token: int, key, future) -> None:
        try:
            handle = future.result()
        except Exception as exc:      # noqa: BLE001 - a broken server must not raise in spin
            if token == self._token:
                self._finish(Status.FAILURE, f"sending the goal to {key[0]} failed: "
                                             f"{exc}", self.clock.now(), notify=True)
            self._ended(key, token)
            return
        accepted = handle is not None and handle.accepted
        if accepted:                  # whatever happens next, its end frees the server
            handle.get_result_async().add_done_callback(
                lambda f: self._on_result(token, key, f))
        if token != self._token:      # given up before the server answered: cancel it now
            e = self.ending.get(key)
            if not accepted:
                self._ended(key, token)
            elif e is not None and e.token == token:
                e.handle = handle
                self._request_cancel(key, e)
            else:
                handle.cancel_goal_async()
            return
        if not accepted:
            self.counts["rejected"] += 1
            self._finish(Status.FAILURE, f"goal for {self.label} rejected by {key[0]}",
                         self.clock.now(), notify=True)
            return
        self._handle, self._acked = handle, True

    def _on_result(self, token: int, key, future) -> None:
        self._ended(key, token)
        if token != self._token or self.result is not None:
            return
        from action_msgs.msg import GoalStatus
        try:
            status = future.result().status
        except Exception as exc:      # noqa: BLE001
            self._finish(Status.FAILURE, f"no result from {key[0]}: {exc}",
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
            self._finish(Status.FAILURE, f"goal for {self.label} {kind} by {key[0]}",
                         now, notify=True)

    def _on_feedback(self, token: int, label: str, feedback) -> None:
        if token != self._token:
            return
        self.last_feedback = feedback.feedback
        self.node.get_logger().info(f"{label} feedback from {self._spec.server}: "
                                    f"{_short(feedback.feedback)}",
                                    throttle_duration_sec=FEEDBACK_PERIOD)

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
