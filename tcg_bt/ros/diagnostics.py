"""A node's health as a ``diagnostic_msgs/DiagnosticArray``: what ``/diagnostics`` carries.

The verdict (errors, warnings, key/values) is the rclpy-free `tcg_bt.ros.session.SessionBook`'s
(`SessionBook.health`); this module only turns it into the message: ERROR when there is an
error, WARN when there is a warning, else OK, with the problems (or the state and session)
as its message. It imports diagnostic_msgs when called.
"""
from __future__ import annotations


def diagnostic_array(name: str, errors: list[str], warnings: list[str],
                     values: dict[str, str], session: int, stamp=None):
    """The ``/diagnostics`` message of node `name` (fully qualified) at `stamp` (a
    ``builtin_interfaces/Time``, or None)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    level = DiagnosticStatus.ERROR if errors else \
        DiagnosticStatus.WARN if warnings else DiagnosticStatus.OK
    problems = errors + warnings
    status = DiagnosticStatus(
        level=level, name=f"tcg_bt: {name}", hardware_id=name,
        message="; ".join(problems) if problems else f"{values['state']}, session {session}",
        values=[KeyValue(key=k, value=v) for k, v in values.items()])
    msg = DiagnosticArray(status=[status])
    if stamp is not None:
        msg.header.stamp = stamp
    return msg
