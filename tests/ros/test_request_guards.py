"""What rclpy lets a client do to the node, guarded (`tcg_bt.ros.request_guards`, issue 23): a
real node in another process gets each request, answers it or ignores it with a warning, and
runs on (a session still starts and ends); the warned-about name is in
`test_node.test_two_nodes_of_one_name_and_namespace_are_warned_about`."""
import pytest

rclpy = pytest.importorskip("rclpy")

from tests.ros_harness import harness, models, ros  # noqa: E402,F401


def parameter_request(name, value):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    v = ParameterValue()
    if isinstance(value, bool):
        v.type, v.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, int):
        v.type, v.integer_value = ParameterType.PARAMETER_INTEGER, value
    elif isinstance(value, float):
        v.type, v.double_value = ParameterType.PARAMETER_DOUBLE, value
    else:
        v.type, v.string_value = ParameterType.PARAMETER_STRING, value
    return SetParameters, SetParameters.Request(parameters=[Parameter(name=name, value=v)])


def still_runs_a_session(h):
    start, stop = h.triggers()
    stop()
    n = len(h.commands)
    assert start().success
    h.spin(lambda: len(h.commands) > n, 30)
    out = h.output()
    assert "Traceback" not in out and "a callback raised" not in out, out


def test_a_negative_clock_is_ignored_with_a_warning(harness):
    """``/clock`` with ``sec: -5`` raised ValueError in rclpy's time source callback and the
    node exited 1 with a traceback; now it is one warning, and time goes on."""
    from rosgraph_msgs.msg import Clock
    h = harness("object_naming", speed=20.0, params={"sessions": 0})
    h.start()
    h.spin(lambda: h.commands, 30)
    h.clock_on = False
    for sec in (-5, -2 ** 31):             # one at a time: /clock keeps the last message only
        msg = Clock()
        msg.clock.sec = sec
        h.clock_pub.publish(msg)
        h.spin(lambda: h.log_has(f"ignored /clock message {sec} s 0 ns: Seconds value must not "
                                 "be negative") or h.proc.poll() is not None, 30)
        assert h.proc.poll() is None, h.output()
    h.clock_on = True
    still_runs_a_session(h)


@pytest.mark.parametrize("name, value, reason", [
    ("", 3, "no such parameter ''"),                    # rclpy made a parameter named ""
    ("", "x", "no such parameter ''"),
    ("undeclared", 1.5, "Invalid access to undeclared parameter"),  # rclpy's
    ("tick_hz", float("nan"), "read-only"),             # rclpy's own refusals, for the record
    ("sessions", -1, "read-only"),
    ("model", "/etc/passwd", "read-only"),
    ("use_sim_time", "yes", "Wrong parameter type, expected 'Type.BOOL' got 'Type.STRING'"),
])
def test_set_parameters_at_run_time_is_refused_with_its_reason(harness, name, value, reason):
    from rcl_interfaces.srv import ListParameters
    h = harness("object_naming", speed=20.0, params={"sessions": 0})
    h.start()
    srv, request = parameter_request(name, value)
    result = h.call(srv, "set_parameters", request).results[0]
    assert not result.successful and reason in result.reason, result
    names = h.call(ListParameters, "list_parameters", ListParameters.Request()).result.names
    assert "" not in names and "undeclared" not in names, names
    still_runs_a_session(h)
