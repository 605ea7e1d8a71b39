"""`tcg-bt ros-ctl` driving a node's services and lifecycle from another process."""
import os
import subprocess
import sys

import pytest

from tests.ros_harness import ROOT, harness, models, ros  # noqa: F401


def _ctl(*args, timeout=20.0):
    return subprocess.run([sys.executable, "-m", "tcg_bt.programs.cli", "ros-ctl", *args],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})


def test_ros_ctl_drives_a_lifecycle_node(ros, harness):
    h = harness("object_naming", speed=20.0, extra=["--lifecycle"],
                params={"executor": "sim", "sessions": 0, "time_scale": 100.0,
                        "autostart": False})
    h.clock_start()
    node = f"{h.base}"
    r = _ctl("state", "--node", node)
    assert r.returncode == 0 and r.stdout.startswith("unconfigured"), r
    r = _ctl("activate", "--node", node)              # not valid before configure
    assert r.returncode == 1 and r.stdout.startswith("failure"), r
    r = _ctl("start", "--node", node)                 # not active
    assert r.returncode == 1 and "not active" in r.stdout, r
    for step in ("configure", "activate"):
        r = _ctl(step, "--node", node)
        assert r.returncode == 0 and r.stdout.startswith("success"), r
    assert _ctl("state", "--node", node).stdout.startswith("active")
    r = _ctl("start", "--node", node)
    assert r.returncode == 0 and "session 1 starting" in r.stdout, r
    h.spin(lambda: h.actions, 30)
    r = _ctl("stop", "--node", node)
    assert r.returncode == 0 and "session 1 stopped" in r.stdout, r
    h.spin(lambda: h.outcomes, 20)
    assert h.outcomes[0]["outcome"] == "stopped"
    r = _ctl("shutdown", "--node", node)
    assert r.returncode == 0, r
    assert h.wait_exit(20) == 0, h.output()
    assert "Traceback" not in h.output()


def test_ros_ctl_without_a_node_fails_naming_the_service(ros):
    r = _ctl("start", "--node", "/nobody/tcg", "--timeout", "1.0")
    assert r.returncode == 1 and "no service /nobody/tcg/start" in r.stderr, r
    r = _ctl("start", "--node", "nobody")
    assert r.returncode == 2 and "--node" in r.stderr, r
    r = _ctl("jump")
    assert r.returncode == 2, r


@pytest.mark.parametrize("node", ["/a/../b", "/ok~", "/a/1b", "/a b", "/" + "x" * 300])
def test_ros_ctl_a_name_ros_refuses_exits_2(node):
    """issue 23: names the old check let through made rclpy raise InvalidServiceNameException
    when the client was made (a traceback, exit 1)."""
    r = _ctl("state", "--node", node, "--timeout", "1.0")
    assert r.returncode == 2 and "Traceback" not in r.stderr, r
    assert r.stderr.strip().splitlines()[-1].startswith(
        "tcg-bt ros-ctl: error: field '--node': a node's full name such as /nao/tcg, got "), r
