"""`tcg-bt bench --quick` runs and its results are right (never judged on a time)."""
import json

from tcg_bt.programs import bench
from tcg_bt.programs.cli import main


def test_quick_bench_parts_give_sane_results():
    r = bench.bench_learning(bench.QUICK_SIZES, log=lambda *a: None)
    assert set(r["learn_s"]) == {"123", "1000"} and all(v > 0 for v in r["learn_s"].values())
    assert r["learn_peak_mib"] > 0
    d = bench.bench_decisions(log=lambda *a: None)
    assert d["decisions_timed"] > 0 and 0 < d["decision_p50_us"] <= d["decision_p99_us"]
    k = bench.bench_session_length(log=lambda *a: None, rounds=2)
    assert set(k["decision_by_k_vs_tick"]) == {str(n) for n in bench.LENGTHS}
    assert all(v > 0 for v in k["decision_by_k_vs_tick"].values()) and k["decision_k64_vs_k1"] > 0
    t = bench.bench_ticks(log=lambda *a: None, quick=True)
    assert t["tick_ratio"] > 0
    s = bench.bench_sessions(log=lambda *a: None, quick=True)
    assert s["sessions_per_s"] > 0


def test_bench_json_is_one_flat_object(capsys, monkeypatch):
    monkeypatch.setattr(bench, "bench_learning", lambda sizes, log: {"learn_s": {"123": 0.01},
                                                                     "learn_peak_mib": 1.0})
    monkeypatch.setattr(bench, "bench_ros", lambda log, quick: (_ for _ in ()).throw(
        RuntimeError("no ROS here")))
    monkeypatch.setattr(bench, "bench_startup", lambda log, quick: {})
    monkeypatch.setattr(bench, "bench_long_demonstration", lambda log, quick: {})
    assert main(["bench", "--quick", "--json"]) == 0
    out, err = capsys.readouterr()
    r = json.loads(out)
    for key in ("learn_s", "learn_peak_mib", "decision_p50_us", "decision_p99_us", "tick_ratio",
                "sessions_per_s", "ros_latency_ms"):
        assert key in r
    assert r["ros_latency_ms"] is None and "ros could not run: no ROS here" in err


def test_quick_bench_json_has_the_ratios_to_its_yardsticks(capsys, monkeypatch):
    """The figures that travel: each is also a ratio to a yardstick measured in the same run."""
    monkeypatch.setattr(bench, "bench_ros", lambda log, quick: {"ros_latency_ms": None})
    assert main(["bench", "--quick", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    sizes = {str(n) for n in bench.QUICK_SIZES}
    for key in ("learn_s", "read_s", "learn_vs_read", "parse_vs_read", "model_bytes"):
        assert set(r[key]) == sizes and all(v > 0 for v in r[key].values()), key
    for n in sizes:     # each ratio is the quotient of the two medians, up to their rounding
        assert abs(r["learn_vs_read"][n] - r["learn_s"][n] / r["read_s"][n]) <= 0.05 * r["learn_vs_read"][n] + 0.01
    assert set(r["learn_peak_mib_per_size"]) == {"1000"} and r["learn_peak_mib"] > 0
    assert set(r["learn_jobs_s"]) == {"1000"} and r["learn_jobs_s"]["1000"] > 0   # and the model was the same
    # the workers' CPU counted: more than this process alone spent on it
    assert r["learn_jobs_cpu_s"]["1000"] > 0 and r["learn_one_cpu_s"]["1000"] > 0
    assert set(r["learn_jobs_auto_vs_one"]) == sizes and set(r["learn_jobs_auto_workers"]) == sizes
    assert all(v >= 1 for v in r["learn_jobs_auto_workers"].values())
    assert set(r["learn_jobs_auto_cpu_vs_one"]) == sizes and all(v > 0 for v in r["learn_jobs_auto_cpu_vs_one"].values())
    # one long demonstration: its peak memory against its size (a model that saves)
    assert r["learn_long_peak_vs_bytes"] > 0 and r["learn_long_bytes"] > 100_000
    # start-up: the command against in-process learning plus a bare interpreter, and its imports
    assert r["learn_cli_vs_inprocess"] > 0 and r["learn_cli_vs_first_inprocess"] > 0 and r["startup_size"] == 1000
    assert r["learn_cli_cpu_vs_inprocess"] > 0
    assert abs(r["learn_cli_vs_inprocess"] - r["startup_learn_s"] / (r["startup_in_process_s"] + r["startup_bare_s"])) < 0.02
    names = [m for m, _, _ in r["import_top"]]
    assert len(names) == bench.IMPORT_TOP and r["import_total_ms"] > 0
    assert "py_trees" not in names and not any(m.startswith("sim_humans") for m in names)
    assert r["read_stream_peak_mib_per_size"]["1000"] > 0 and r["learn_list_peak_mib_per_size"]["1000"] > 0
    assert r["count_fit_stream_peak_mib_per_size"]["1000"] > 0
    assert r["decisions_timed"] > 0 and r["plain_tick_p50_us"] > 0
    assert r["decision_vs_tick"] > 0
    assert r["decision_p99_vs_tick"] > 0 and r["tick_ratio"] > 0 and r["sessions_per_s"] > 0
    assert set(r["decision_by_k_vs_tick"]) == {"1", "2", "4", "8", "16", "32", "64"}
    assert r["decision_k64_vs_k1"] > 0
    table = bench.format_table(r)
    assert "the read-only pass" in table and "decision / plain Selector tick" in table
    assert "decision at k=64 / at k=1" in table
    assert "learn --jobs auto / one process" in table and "(in-process + bare python)" in table
    assert "imports of tcg-bt learn" in table and "learn one long demonstration, peak / its bytes" in table


def test_read_only_yardstick_reads_every_file(tmp_path):
    (tmp_path / "a.txt").write_text("COMMAND_0_s 0\nCOMMAND_0_e 1\n")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "b.txt").write_text("PROMPT_0_s 0\nPROMPT_0_e 1\n")
    assert bench.read_only([tmp_path]) == 8


def test_import_times_are_read_from_python_x_importtime():
    err = ("import time: self [us] | cumulative | imported package\n"
           "import time:       120 |        120 |   yaml.reader\n"
           "import time:      2500 |       9000 | tcg_bt.learning\n"
           "some other line\n")
    assert bench._import_times(err) == [("yaml.reader", 0.12, 0.12), ("tcg_bt.learning", 2.5, 9.0)]
