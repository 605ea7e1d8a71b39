"""`tcg-bt bench --quick` runs and its results are right (never judged on a time)."""
import json

from tcg_bt import bench
from tcg_bt.cli import main


def test_quick_bench_parts_give_sane_results():
    r = bench.bench_learning(bench.QUICK_SIZES, log=lambda *a: None)
    assert set(r["learn_s"]) == {"123", "1000"} and all(v > 0 for v in r["learn_s"].values())
    assert r["learn_peak_mib"] > 0
    d = bench.bench_decisions(log=lambda *a: None)
    assert d["decisions_timed"] > 0 and 0 < d["decision_p50_us"] <= d["decision_p99_us"]
    t = bench.bench_ticks(log=lambda *a: None, quick=True)
    assert t["tick_ratio"] > 0
    s = bench.bench_sessions(log=lambda *a: None, quick=True)
    assert s["sessions_per_s"] > 0


def test_bench_json_is_one_flat_object(capsys, monkeypatch):
    monkeypatch.setattr(bench, "bench_learning", lambda sizes, log: {"learn_s": {"123": 0.01},
                                                                     "learn_peak_mib": 1.0})
    monkeypatch.setattr(bench, "bench_ros", lambda log, quick: (_ for _ in ()).throw(
        RuntimeError("no ROS here")))
    assert main(["bench", "--quick", "--json"]) == 0
    out, err = capsys.readouterr()
    r = json.loads(out)
    for key in ("learn_s", "learn_peak_mib", "decision_p50_us", "decision_p99_us", "tick_ratio",
                "sessions_per_s", "ros_latency_ms"):
        assert key in r
    assert r["ros_latency_ms"] is None and "ros could not run: no ROS here" in err
