"""Day-one tooling: --version, a shipped model by name, the params file of docs/ros.md."""
import re
import subprocess
import sys

import pytest
from tests.ros_harness import ROOT, harness, models, ros  # noqa: F401

import tcg_bt
from sim_humans import Participant


@pytest.mark.parametrize("cmd", [["tcg_bt.programs.cli"], ["tcg_bt.programs.cli", "ros"], ["tcg_bt.programs.ros"]])
def test_version(cmd):
    r = subprocess.run([sys.executable, "-m", *cmd, "--version"], capture_output=True,
                       text=True, cwd=ROOT, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == f"tcg-bt {tcg_bt.__version__}", r


def test_shipped_model_by_name(ros, harness):
    h = harness("object_naming", tree="object_naming", human=Participant.scripted("correct"),
                params={"exit_when_done": True}, model_arg=False,
                extra=["--model", "object_naming"])
    h.start()
    assert h.wait_exit() == 0, h.output()
    assert h.sequence == ["COMMAND", "REWARD"], h.output()
    assert "tcg_bt/models/object_naming.yaml" in h.output()


def test_unknown_model_name_exits_2(ros):
    r = subprocess.run([sys.executable, "-m", "tcg_bt.programs.ros", "--model", "no_such_task"],
                       capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert r.returncode == 2 and "no_such_task" in r.stderr and "Traceback" not in r.stderr, r


def test_readme_params_file(ros, harness, tmp_path):
    text = (ROOT / "docs" / "ros.md").read_text()
    block = re.search(r"<!-- params-example -->\n```yaml\n(.*?)```", text, re.S).group(1)
    path = tmp_path / "nao.yaml"
    path.write_text(block)
    h = harness("object_naming", tree="object_naming", human=Participant.scripted("correct"),
                params={"exit_when_done": True, "sessions": 1}, model_arg=False,
                ros_extra=["--params-file", str(path)], perception="oneshot",
                speech_topic="speech")
    h.start()
    assert h.wait_exit() == 0, h.output()
    assert h.sequence == ["COMMAND", "REWARD"], h.output()
    out = h.output()
    assert "tcg_bt/models/object_naming.yaml" in out and "on observation2: a complete" in out


def test_print_params_writes_a_params_file_the_node_runs_with(ros, harness, tmp_path):
    """tcg-bt ros --print-params (no ROS needed): every parameter at its default with its
    description; the node runs with the file as it is (a session on the shipped model)."""
    import yaml

    from tcg_bt.ros.parameters import PARAMETERS
    r = subprocess.run([sys.executable, "-m", "tcg_bt.programs.cli", "ros", "--print-params"],
                       capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert r.returncode == 0 and r.stderr == "", r
    values = yaml.safe_load(r.stdout)["/**"]["ros__parameters"]
    assert list(values) == list(PARAMETERS)
    assert values == {**{k: d for k, (d, _doc) in PARAMETERS.items()}, "model": "object_naming"}
    assert "# how robot actions run: topics" in r.stdout
    path = tmp_path / "tcg.yaml"
    path.write_text(r.stdout)
    h = harness("object_naming", human=Participant.scripted("correct"), model_arg=False,
                params={"exit_when_done": True}, ros_extra=["--params-file", str(path)])
    h.start()
    assert h.wait_exit() == 0, h.output()
    assert h.sequence == ["COMMAND", "REWARD"], h.output()
    assert "tcg_bt/models/object_naming.yaml" in h.output()


def test_a_callback_that_raises_is_one_warning_and_the_node_spins_on():
    """The last guard (issue 23): whatever a callback raises (rclpy's own included) is one
    rate-limited warning naming the exception and where it was raised, never the process's
    end; the next turn spins as usual."""
    from tcg_bt.programs.ros import _spin_once

    class Executor:
        turns = 0

        def spin_once(self, timeout_sec):
            self.turns += 1
            if self.turns == 1:
                raise ValueError("Seconds value must not be negative")

    class Warnings:
        said = []

        def warn(self, kind, text):
            self.said.append((kind, text))

    class Node:
        warnings = Warnings()

    ex, node = Executor(), Node()
    _spin_once(ex, node)
    _spin_once(ex, node)
    assert ex.turns == 2
    (kind, text), = node.warnings.said
    assert kind == "callback" and text.startswith("a callback raised ValueError at test_ros.py:")
    assert text.endswith(": Seconds value must not be negative (ignored; the node runs on)")
