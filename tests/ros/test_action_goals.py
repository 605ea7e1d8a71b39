"""The goals file of ``executor:=action`` (`tcg_bt.ros.action_goals`): every error names the file
and the field, and the node exits 2 before any session."""
import os
import subprocess
import sys

import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("test_msgs")

import yaml  # noqa: E402

from tests.ros_harness import ROOT, models, ros  # noqa: E402,F401

FIB = "test_msgs/action/Fibonacci"


def test_goals_are_built_once_per_action_from_default_and_overrides():
    from tcg_bt.ros.action_goals import GoalSpec, load_goals
    goals = load_goals({"default": {"server": "/s", "type": FIB, "goal": {"order": 1}},
                        "PROMPT": {"goal": {"order": 7}}}, ["COMMAND", "PROMPT"])
    assert goals == {"COMMAND": GoalSpec("/s", FIB, {"order": 1}),
                     "PROMPT": GoalSpec("/s", FIB, {"order": 7})}


@pytest.mark.parametrize("goals, message, field", [
    (None, "cannot read action goals", None),
    ({"default": {"server": "/s", "type": "nope_msgs/action/Dance", "goal": {}}},
     "cannot import action type nope_msgs/action/Dance", "default.type"),
    ({"default": {"server": "/s", "type": "test_msgs/Fibonacci"}}, "pkg/action/Type", "default.type"),
    ({"default": {"server": "/s", "type": FIB}, "COMMAND": {"goal": {"speed": 3}}},
     "has no field 'speed'", "COMMAND.goal.speed"),
    ({"default": {"server": "/s", "type": FIB, "goal": {"order": "{phrase}"}}},
     "does not fit int32", "default.goal.order"),
    ({"default": {"server": "/s", "type": FIB}, "DANCE": {}}, "not an action of the model", "DANCE"),
    ({"COMMAND": {"server": "/s", "type": FIB}}, "no server for ABORT", "ABORT.server"),
    # issue 23: rclpy's own error when the client was made (exit 2, but naming neither)
    ({"default": {"server": "/bad name", "type": FIB}}, "an action server's name is a ROS name",
     "default.server"),
    ({"default": {"server": "/s", "type": FIB}, "PROMPT": {"server": "/a//b"}},
     "got '/a//b'", "PROMPT.server"),
])
def test_bad_goals_file_exits_2(ros, models, tmp_path, goals, message, field):
    path = tmp_path / "goals.yaml"
    if goals is not None:
        path.write_text(yaml.safe_dump(goals))
    r = subprocess.run([sys.executable, "-m", "tcg_bt.programs.cli", "ros", "--model",
                        str(models["object_naming"][0]), "--ros-args", "-p", "executor:=action",
                        "-p", f"action_goals:={path}"], capture_output=True, text=True, cwd=ROOT,
                       timeout=60, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 2, r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert str(path) in last and message in last and "Traceback" not in r.stderr, r.stderr
    if field:
        assert f"field {field!r}" in last, last
