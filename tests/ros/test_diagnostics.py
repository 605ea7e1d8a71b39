"""The node's health as a ``/diagnostics`` message (`tcg_bt.ros.diagnostics`): the level follows
the worst problem, the message lists the problems (or the state and session). The verdict
itself is tested in `test_session`, the topic through a node in `test_node`."""
import pytest

pytest.importorskip("diagnostic_msgs")

from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402

from tcg_bt.ros.diagnostics import diagnostic_array  # noqa: E402


@pytest.mark.parametrize("errors, warnings, level, message", [
    ([], [], DiagnosticStatus.OK, "running, session 3"),
    ([], ["w1", "w2"], DiagnosticStatus.WARN, "w1; w2"),
    (["e"], ["w"], DiagnosticStatus.ERROR, "e; w"),
])
def test_level_and_message(errors, warnings, level, message):
    msg = diagnostic_array("/nao/tcg", errors, warnings, {"state": "running", "k": "v"}, 3)
    (status,) = msg.status
    assert status.level == level and status.message == message
    assert status.name == "tcg_bt: /nao/tcg" and status.hardware_id == "/nao/tcg"
    assert [(kv.key, kv.value) for kv in status.values] == [("state", "running"), ("k", "v")]
