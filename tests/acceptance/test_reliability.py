"""Hostile inputs and faults that need more than a file in tests/acceptance/malformed/ (issue 13):
special files and unreadable folders, saving (atomic, modes, symlinks, disk full,
concurrent writers), DOT escaping, corrupt rosbags."""
import errno
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from sim_humans.operator import TRANSITIONS, generate, write_set
from tcg_bt import InputError, learn, read_demonstrations
from tcg_bt.programs.cli import main
from tcg_bt.demonstrations import parse_yaml
from tcg_bt.model import dumps, load, loads, save
from tests.tree_edits import apply_edits, paths

ROOT = Path(__file__).resolve().parents[2]
MODEL = ROOT / "models" / "object_naming.yaml"
T = ",".join(TRANSITIONS["object_naming"])


def _demos(folder: Path, n: int = 3) -> Path:
    write_set(generate("object_naming", n, seed=2), folder, fmt="text",
              transitions=TRANSITIONS["object_naming"])
    return folder


def _learn(capsys, *argv) -> tuple[int, str]:
    rc = main(["learn", *map(str, argv)])
    return rc, capsys.readouterr().err


# --- special files, unreadable entries: refused, never skipped, never hanging ----------------
def test_a_fifo_in_a_demonstration_folder_is_refused_without_blocking(tmp_path, capsys):
    folder = _demos(tmp_path / "demos")
    os.mkfifo(folder / "pipe.txt")          # nobody ever writes to it: opening it would block
    rc, err = _learn(capsys, folder, "--transitions", T, "-o", tmp_path / "m.yaml")
    assert rc == 2
    assert "pipe.txt: cannot read file: a FIFO, expected a regular file" in err
    assert not (tmp_path / "m.yaml").exists()


def test_a_fifo_as_model_or_tree_is_refused(tmp_path, capsys):
    os.mkfifo(tmp_path / "m.yaml")
    assert main(["show", str(tmp_path / "m.yaml")]) == 2
    assert "cannot read model: a FIFO, expected a regular file" in capsys.readouterr().err
    os.mkfifo(tmp_path / "t.xml")
    assert main(["run", str(tmp_path / "t.xml"), "--model", str(MODEL), "--quiet"]) == 2
    assert "t.xml: cannot read tree: a FIFO" in capsys.readouterr().err


def test_an_unreadable_subfolder_is_an_error_not_skipped(tmp_path, capsys, monkeypatch):
    folder = _demos(tmp_path / "demos")
    sub = _demos(folder / "more", 2)
    real = os.scandir

    def scandir(path="."):                  # as for a folder without read permission (we may be root)
        if os.fspath(path) == str(sub):
            raise PermissionError(errno.EACCES, "Permission denied", str(sub))
        return real(path)

    monkeypatch.setattr(os, "scandir", scandir)
    rc, err = _learn(capsys, folder, "--transitions", T, "-o", tmp_path / "m.yaml")
    assert rc == 2
    assert f"{sub}: cannot read folder: Permission denied" in err


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads any file")
def test_an_unreadable_file_is_an_error(tmp_path, capsys):
    folder = _demos(tmp_path / "demos")
    victim = sorted(folder.iterdir())[0]
    victim.chmod(0)
    rc, err = _learn(capsys, folder, "--transitions", T)
    assert rc == 2 and f"{victim}: cannot read file: Permission denied" in err


def test_symlinks_in_a_demonstration_folder(tmp_path, capsys):
    folder = _demos(tmp_path / "demos")
    (folder / "loop").symlink_to(folder)
    rc, err = _learn(capsys, folder, "--transitions", T)
    assert rc == 2 and "a symbolic link to a folder inside a demonstration folder" in err
    (folder / "loop").unlink()
    (folder / "dangling.txt").symlink_to(tmp_path / "nowhere")
    rc, err = _learn(capsys, folder, "--transitions", T)
    assert rc == 2 and "dangling.txt: cannot read file: No such file or directory" in err


def test_a_symlink_to_another_file_never_shows_its_content(tmp_path, capsys):
    secret = tmp_path / "secret"
    secret.write_text("hunter2 is the password\n")
    (tmp_path / "demo.txt").symlink_to(secret)
    rc, err = _learn(capsys, tmp_path / "demo.txt", "--transitions", T)
    assert rc == 2 and "got 4 fields" in err and "hunter2" not in err and "password" not in err


# --- saving --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def model():
    return load(MODEL)


def test_save_keeps_the_mode_and_leaves_no_temporary_file(tmp_path, model):
    out = tmp_path / "m.yaml"
    out.write_text("old")
    out.chmod(0o640)
    save(model, out)
    assert out.stat().st_mode & 0o777 == 0o640
    assert load(out) == model
    assert [p.name for p in tmp_path.iterdir()] == ["m.yaml"]


def test_save_refuses_to_replace_a_symlink_or_a_folder(tmp_path, model):
    target = tmp_path / "target.yaml"
    target.write_text("keep me")
    link = tmp_path / "link.yaml"
    link.symlink_to(target)
    with pytest.raises(InputError, match="it is a symbolic link; refusing to replace it"):
        save(model, link)
    assert link.is_symlink() and target.read_text() == "keep me"
    with pytest.raises(InputError, match="it is a folder; refusing to replace it"):
        save(model, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.yaml", "target.yaml"]


@pytest.mark.parametrize("where,err", [("write", errno.ENOSPC), ("mkstemp", errno.EROFS),
                                       ("replace", errno.EACCES), ("fsync", errno.EIO)])
def test_an_os_error_while_saving_is_an_input_error_and_leaves_the_old_file(tmp_path, model, monkeypatch,
                                                                          where, err):
    out = tmp_path / "m.yaml"
    out.write_text("old")

    def fail(*a, **k):
        raise OSError(err, os.strerror(err))

    import tempfile
    target = {"write": (os, "write"), "mkstemp": (tempfile, "mkstemp"), "replace": (os, "replace"),
              "fsync": (os, "fsync")}[where]
    monkeypatch.setattr(*target, fail)
    with pytest.raises(InputError) as info:
        save(model, out)
    assert str(out) in str(info.value)
    assert ("disk full" if err == errno.ENOSPC else os.strerror(err)) in str(info.value)
    monkeypatch.undo()
    assert out.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["m.yaml"]


def test_learn_into_a_full_disk_exits_2_with_no_temporary_file(tmp_path, capsys, monkeypatch):
    demos = _demos(tmp_path / "demos")
    out_dir = tmp_path / "out"
    out_dir.mkdir()

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "write", full)
    rc, err = _learn(capsys, demos, "--transitions", T, "-o", out_dir / "m.yaml")
    monkeypatch.undo()
    assert rc == 2 and "m.yaml: cannot write model: disk full" in err
    assert list(out_dir.iterdir()) == []


WRITER = textwrap.dedent("""
    import sys
    from tcg_bt.model import load, save
    m = load(sys.argv[1])
    m.tolerance = float(sys.argv[3])          # each writer writes a model of its own
    for _ in range(int(sys.argv[4])):
        save(m, sys.argv[2])
""")
READER = textwrap.dedent("""
    import os, sys, time
    from tcg_bt.model import load
    bad = reads = 0
    stop = sys.argv[2]
    while not os.path.exists(stop) or reads < 20:
        try:
            load(sys.argv[1])
        except Exception as exc:
            bad += 1
            print(type(exc).__name__, exc, file=sys.stderr)
        reads += 1
    print(reads, bad)
""")


def test_concurrent_writers_and_readers_never_see_a_torn_file(tmp_path, model):
    out = tmp_path / "m.yaml"
    save(model, out)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    stop = tmp_path / "stop"
    readers = [subprocess.Popen([sys.executable, "-c", READER, str(out), str(stop)], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
               for _ in range(2)]
    writers = [subprocess.Popen([sys.executable, "-c", WRITER, str(MODEL), str(out), str(0.01 * (i + 1)),
                                 "60"], env=env, stderr=subprocess.PIPE, text=True)
               for i in range(4)]
    for w in writers:
        assert w.wait(timeout=600) == 0, w.stderr.read()
    stop.touch()
    for r in readers:
        stdout, stderr = r.communicate(timeout=600)
        reads, bad = map(int, stdout.split())
        assert bad == 0, stderr
        assert reads >= 20
    final = load(out)                       # the last complete writer's model
    assert final.tolerance in {0.01, 0.02, 0.03, 0.04}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.yaml", "stop"]


# --- times and labels: anything learned loads back ----------------------------------------
def test_times_at_the_bound_learn_a_model_that_loads_back():
    text = textwrap.dedent("""
        demonstrations:
          - name: far
            actions:
              - [COMMAND, -1.0e+12, 1.0e+12]
              - [CORRECT, 1.0e+12, 1.0e+12]
              - [REWARD, 1.0e+12, 1.0e+12]
    """)
    demos, trans = parse_yaml(text, "far.yaml", ["CORRECT"])
    m = learn(demos, trans)
    assert loads(dumps(m)) == m


def test_a_saved_model_has_no_aliases_even_with_shared_objects(model):
    import copy
    m = copy.deepcopy(model)
    shared = ["a", "b"]
    m.summary = {**m.summary, **{f"k{i}": shared for i in range(100)}}   # beyond the alias budget
    text = dumps(m)
    assert "&" not in text and "*" not in text
    assert loads(text) == m


def test_dot_output_escapes_labels(tmp_path, capsys):
    import yaml
    evil, slash = 'A"]; evil [shape=box]; "x', 'B\\ "q"'          # B\ "q"
    (tmp_path / "d.yaml").write_text(yaml.safe_dump({"transitions": ["OK"], "demonstrations": [
        {"name": "d", "actions": [[evil, 0.0, 1.0], ["OK", 1.5, 2.0], [slash, 3.0, 4.0]]}]}))
    out = tmp_path / "m.yaml"
    assert main(["learn", str(tmp_path / "d.yaml"), "-o", str(out)]) == 0
    capsys.readouterr()
    assert main(["show", str(out), "--dot"]) == 0
    dot = capsys.readouterr().out
    assert '"A\\"]; evil [shape=box]; \\"x" [shape=circle];' in dot
    assert '"B\\\\ \\"q\\"" [shape=doublecircle];' in dot
    for line in dot.splitlines():           # every quote inside a label is escaped
        assert line.replace('\\\\', '').replace('\\"', '').count('"') % 2 == 0, line


# --- rosbags ---------------------------------------------------------------------------------
def test_a_corrupt_bag_message_exits_2_naming_the_bag(tmp_path, capsys):
    pytest.importorskip("rosbags")
    import sqlite3
    from tcg_bt.ros.bags import write_bag
    bag = write_bag(tmp_path / "bag", generate("object_naming", 2, seed=1))
    db = next(bag.glob("*.db3"))
    with sqlite3.connect(db) as c:
        c.execute("update messages set data = x'0001' where id = 3")
    rc = main(["learn", "--bag", str(bag), "--session-topic", "/session", "-o", str(tmp_path / "m.yaml")])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert f"{bag}, field '/robot/action': corrupt message at 1700000002.873999834 s (AnyReaderError)" in err


def test_a_fifo_as_a_bag_is_refused(tmp_path, capsys):
    pytest.importorskip("rosbags")
    os.mkfifo(tmp_path / "bag.mcap")
    assert main(["learn", "--bag", str(tmp_path / "bag.mcap")]) == 2
    assert "bag.mcap: cannot read bag: a FIFO, expected a regular file" in capsys.readouterr().err


def test_a_bag_with_a_reserved_label_is_refused(tmp_path, capsys):
    pytest.importorskip("rosbags")
    from tcg_bt.demonstrations import parse_text
    from tcg_bt.ros.bags import write_bag
    demo = parse_text("END_0_s 0.0\nEND_0_e 1.0\n", "x.txt")
    bag = write_bag(tmp_path / "bag", [demo], session_topic=None)
    assert main(["learn", "--bag", str(bag)]) == 2
    assert "robot action 'END' has a reserved name" in capsys.readouterr().err


# --- the ROS node's own input files (params file, action goals) go the same way in ------------
BOMB = "\n".join(["a0: &a0 [x, x, x, x, x, x, x, x, x]"] + [
    f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 10)]) + "\n"


@pytest.mark.parametrize("kind", ["fifo", "bomb", "digits"])
def test_params_and_goal_files_are_read_with_the_limits(tmp_path, kind):
    pytest.importorskip("rclpy")
    from tcg_bt.ros.action_goals import load_goals
    from tcg_bt.ros.parameters import check_params_files
    path = tmp_path / "f.yaml"
    if kind == "fifo":
        os.mkfifo(path)
    else:
        path.write_text(BOMB if kind == "bomb" else "tcg:\n  ros__parameters:\n    tick_hz: " + "9" * 5000 + "\n")
    says = {"fifo": "a FIFO, expected a regular file", "bomb": "more than 64 alias references",
            "digits": "integer of 5000 digits"}[kind]
    for call in (lambda: check_params_files(["--params-file", str(path)]),
                 lambda: load_goals(path, ["COMMAND"])):
        with pytest.raises(InputError) as info:
            call()
        assert str(path) in str(info.value) and says in str(info.value)


# --- issue 23: any edit of a kept statistics block: a clear error, or a model that loads --------
def _kept_base():
    from tcg_bt.model import to_dict
    demos = generate("object_naming", 4, seed=3)
    return to_dict(learn(demos, TRANSITIONS["object_naming"], keep_statistics=True))


STAT_BASE = _kept_base()
STAT_PATHS = sorted(set(paths(STAT_BASE["statistics"])), key=repr)


def _stat_values():
    from hypothesis import strategies as st
    names = ["END", "START", "TIMEOUT", "ABORT", "COMMAND", "PROMPT", "REWARD", "CORRECT",
             "INCORRECT", "none", "b", "auto", "0/1", "-1/1", "1/0", "3/2", "9" * 30 + "/1"]
    return st.one_of(st.none(), st.booleans(), st.integers(-10**20, 10**20),
                     st.sampled_from([0, -1, 1, 2, 6, 7, 10**14, 10**15, 400, -2]),
                     st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=4),
                     st.sampled_from(names), st.lists(st.integers(-2, 80), max_size=3),
                     st.lists(st.sampled_from(names), max_size=4),
                     st.dictionaries(st.sampled_from(names), st.integers(-1, 3), max_size=2))


def test_any_edit_of_kept_statistics_is_an_input_error_or_a_model_that_loads(tmp_path_factory):
    """A property over the statistics `learn --update` reads: 1-3 fields of a real block set
    to any value (or deleted); the update either stops with an `InputError` naming a field,
    or gives a model whose saved file loads (and nothing else is written)."""
    import copy
    import math
    from datetime import timedelta
    from hypothesis import HealthCheck, event, given, settings
    from hypothesis import strategies as st
    from tcg_bt.learning import update
    from tcg_bt.model import from_dict

    base = from_dict(STAT_BASE)
    new = generate("object_naming", 2, seed=9)
    out_dir = tmp_path_factory.mktemp("fuzz")

    @settings(max_examples=400, deadline=timedelta(seconds=20), database=None,
              suppress_health_check=[HealthCheck.too_slow])
    @given(st.lists(st.tuples(st.sampled_from(STAT_PATHS), _stat_values(), st.booleans()),
                    min_size=1, max_size=3))
    def check(edits):
        stats = copy.deepcopy(STAT_BASE["statistics"])
        apply_edits(stats, edits)
        model = copy.copy(base)
        model.statistics = stats
        out = out_dir / "m.yaml"
        try:
            merged = update(model, new, TRANSITIONS["object_naming"], check=False)
            save(merged, out)
        except InputError as exc:
            event("refused")
            assert exc.field or exc.path, exc
            assert not out.exists()
            return
        event("updated")
        again = load(out)
        assert again == merged
        assert all(math.isfinite(n.duration) and n.duration >= 0 for n in again.nodes.values())
        out.unlink()

    check()


# --- issue 23: what a small valid model can ask for is bounded ----------------------------------
LOOP_MODEL = """\
format: tcg-bt/1
tolerance: 0.05
relations: allen
fallback: null
max_wait: 5.0
transitions: [OK]
nodes:
  A: {{duration: 0.0, timeout: 0.0, count: {n}, terminal: 1, start: 1, waits: true, group: 0}}
edges:
- {{origin: A, destination: A, trigger: TIMEOUT, wait: 0.0, count: {loops}}}
groups:
- members: [A]
  features: []
  factors: {{}}
  tables:
  - features: []
    counts:
      (): {{A: {loops}, END: 1}}
summary: {{demonstrations: 1, longest: {longest}}}
"""


def _loop_model(longest: int):
    """Zero-length actions that always choose themselves again (an ending is possible but
    never the likeliest): no simulated time passes, only the bounds end a session."""
    return loads(LOOP_MODEL.format(n=10**6 + 1, loops=10**6, longest=longest))


def test_a_huge_longest_is_refused_and_the_largest_allowed_bounds_a_session():
    from tcg_bt.demonstrations import Action, Demonstration
    from tcg_bt.policy import PolicySelector
    from tcg_bt.replay import max_replayed, replay_one
    from tcg_bt.model.schema import MAX_ACTIONS
    with pytest.raises(InputError, match=r"field 'summary.longest': must be at most 10000, got 1000000"):
        _loop_model(10**6)
    model = _loop_model(MAX_ACTIONS)
    sel = PolicySelector(model)
    assert sel.max_actions == 2 * MAX_ACTIONS + 2
    # a short recording: the replay stops at twice its actions (and 2), with the reason
    short = Demonstration("short", [Action("A", 0.0, 0.0, False)], "short.txt")
    r = replay_one(model, short)
    assert len(r.produced) == max_replayed(1) == 4
    assert r.reason == "cut: more than 4 actions at one instant (twice the recording's, and 2)"
    # a recording longer than the model's longest: the selector's own bound ends the session
    long = Demonstration("long", [Action("A", 0.0, 0.0, False)] * (MAX_ACTIONS + 1), "long.txt")
    r = replay_one(model, long, selector=sel)
    assert len(r.produced) <= 2 * MAX_ACTIONS + 2
    assert len(sel.decisions) <= 2 * MAX_ACTIONS + 3      # and the one that ended it
    assert not r.match


# --- issue 23: `tcg-bt demos` and OS errors: exit 2 naming the folder, nothing half-written ------
def _demos_cli(capsys, out, *extra) -> tuple[int, str]:
    rc = main(["demos", "object_naming", str(out), "--n", "3", *map(str, extra)])
    return rc, capsys.readouterr().err


def test_demos_into_a_file_or_under_a_file_is_exit_2(tmp_path, capsys):
    f = tmp_path / "f"
    f.write_text("keep me")
    rc, err = _demos_cli(capsys, f)
    assert rc == 2 and f"{f}: cannot write demonstrations: it is a file, expected a folder" in err
    rc, err = _demos_cli(capsys, f / "sub" / "set")
    assert rc == 2 and f"{f / 'sub' / 'set'}: cannot write demonstrations: {f} is a file, not a folder" in err
    assert f.read_text() == "keep me" and [p.name for p in tmp_path.iterdir()] == ["f"]


def test_demos_with_a_name_too_long_is_exit_2(tmp_path, capsys):
    rc, err = _demos_cli(capsys, tmp_path / ("x" * 300) / "set")
    assert rc == 2 and "cannot write demonstrations: File name too long" in err
    assert list(tmp_path.iterdir()) == []


def test_demos_into_a_read_only_folder_is_exit_2(tmp_path, capsys, monkeypatch):
    import tempfile

    def read_only(*a, **k):              # as on a read-only file system (we may be root)
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    monkeypatch.setattr(tempfile, "mkdtemp", read_only)
    rc, err = _demos_cli(capsys, tmp_path / "set")
    assert rc == 2 and f"{tmp_path / 'set'}: cannot write demonstrations: {os.strerror(errno.EROFS)}" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into any folder")
def test_demos_into_a_folder_without_write_permission_is_exit_2(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        rc, err = _demos_cli(capsys, ro / "set")
    finally:
        ro.chmod(0o755)
    assert rc == 2 and "cannot write demonstrations: Permission denied" in err
    assert list(ro.iterdir()) == []


@pytest.mark.parametrize("existing", [False, True])
def test_demos_on_a_full_disk_leave_nothing_behind(tmp_path, capsys, monkeypatch, existing):
    out = tmp_path / "set"
    if existing:
        out.mkdir()
        (out / "mine.txt").write_text("keep me")
    real = Path.write_text
    calls = []

    def full_after_two(self, *a, **k):
        calls.append(self)
        if len(calls) > 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(self, *a, **k)

    monkeypatch.setattr(Path, "write_text", full_after_two)
    rc, err = _demos_cli(capsys, out, "--split", 2)
    monkeypatch.undo()
    assert rc == 2 and f"{out}: cannot write demonstrations: disk full" in err
    assert len(calls) == 3
    assert sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*")) == \
        (["set", "set/mine.txt"] if existing else [])


def test_demos_are_moved_into_place_beside_what_is_there(tmp_path, capsys):
    out = tmp_path / "a" / "b"
    rc, err = _demos_cli(capsys, out, "--split", 2)
    assert rc == 0, err
    assert sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*")) == [
        "a", "a/b", "a/b/train", "a/b/train/object_naming_000.txt", "a/b/train/object_naming_001.txt",
        "a/b/validation", "a/b/validation/object_naming_002.txt"]
    (out / "train" / "mine.txt").write_text("keep me")
    rc, err = _demos_cli(capsys, out, "--split", 1)
    assert rc == 0, err
    assert sorted(p.name for p in (out / "train").iterdir()) == ["mine.txt", "object_naming_000.txt",
                                                                 "object_naming_001.txt"]
    assert (out / "train" / "mine.txt").read_text() == "keep me"
    assert not [p for p in tmp_path.rglob(".*")]          # no temporary folder left


# --- issue 23: names that are not UTF-8, and a model that would not load is never written ------
def test_a_file_name_that_is_not_utf8_is_written_escaped(tmp_path, capsys):
    folder = _demos(tmp_path / "demos", 2)
    odd = os.fsdecode(os.fsencode(str(folder)) + b"/x\xff.txt")
    os.rename(sorted(folder.iterdir())[0], odd)
    out = tmp_path / "m.yaml"
    rc, err = _learn(capsys, odd, "--transitions", T, "--keep-statistics", "-o", out)
    assert rc == 0, err
    m = load(out)
    assert m.summary["sources"] == [os.fsencode(odd).decode("utf-8", "backslashreplace")]
    assert m.summary["sources"][0].endswith("x\\xff.txt")
    rc, err = _learn(capsys, "--update", out, folder, "-o", out)      # its statistics name it too
    assert rc == 0, err
    assert load(out).summary["demonstrations"] == 3
    rc = main(["show", str(out)])
    assert rc == 0 and "3 demonstrations" in capsys.readouterr().out


def test_save_never_writes_a_model_that_would_not_load(tmp_path, model):
    import copy
    from tcg_bt.errors import ModelError
    bad = copy.deepcopy(model)
    bad.nodes["PROMPT"].group = 1                  # a member of groups[0] that says 1
    out = tmp_path / "m.yaml"
    with pytest.raises(ModelError, match=r"m.yaml, field 'nodes.PROMPT.group': not written, it would "
                                         r"not load: group 1, but the node is a member of groups\[0\]"):
        save(bad, out)
    assert list(tmp_path.iterdir()) == []


# --- issue 23: one writer per model: two `learn --update M -o M` lose nothing --------------------
UPDATE = textwrap.dedent("""
    import sys
    from tcg_bt.programs.cli import main
    sys.exit(main(["learn", "--update", sys.argv[1], sys.argv[2], "-o", sys.argv[1]]))
""")


def test_two_updates_of_one_model_at_once_both_count(tmp_path, capsys):
    from tcg_bt.files import exclusive_lock
    m = tmp_path / "m.yaml"
    rc, err = _learn(capsys, _demos(tmp_path / "first", 3), "--transitions", T, "--keep-statistics",
                     "-o", m)
    assert rc == 0, err
    more = []
    for i in range(2):
        folder = tmp_path / f"more{i}"
        write_set(generate("object_naming", 4, seed=10 + i), folder, fmt="text",
                  transitions=TRANSITIONS["object_naming"])
        more.append(folder)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    before = m.read_bytes()
    with exclusive_lock(m, "model"):         # as a first update still running: both must wait
        procs = [subprocess.Popen([sys.executable, "-c", UPDATE, str(m), str(f)], env=env,
                                  stderr=subprocess.PIPE, text=True) for f in more]
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not all(
                p.poll() is not None or _said_waiting(p) for p in procs):
            time.sleep(0.1)
        assert [p.poll() for p in procs] == [None, None]
        assert m.read_bytes() == before
    errs = []
    for p in procs:
        _, rest = p.communicate(timeout=600)
        errs.append(p.waited + rest)
        assert p.returncode == 0, errs[-1]
    assert all("m.yaml: waiting for another writer of this model to finish" in e for e in errs)
    assert load(m).summary["demonstrations"] == 3 + 4 + 4
    assert sorted(p.name for p in tmp_path.iterdir()) == ["first", "m.yaml", "more0", "more1"]


def _said_waiting(proc) -> bool:
    """Whether `proc` has written its waiting line to stderr (read without blocking)."""
    import selectors
    if not hasattr(proc, "waited"):
        proc.waited = ""
        os.set_blocking(proc.stderr.fileno(), False)
    sel = selectors.DefaultSelector()
    sel.register(proc.stderr, selectors.EVENT_READ)
    if sel.select(timeout=0):
        chunk = proc.stderr.read()
        proc.waited += chunk or ""
    sel.close()
    return "waiting for another writer" in proc.waited


def test_a_demonstration_longer_than_the_bound_is_learned_but_never_written(tmp_path, capsys):
    from tcg_bt.model.schema import MAX_ACTIONS
    demo = tmp_path / "long.txt"
    demo.write_text("".join(f"A_{i}_s {0.6 * i:.1f}\nA_{i}_e {0.6 * i + 0.5:.1f}\n"
                            for i in range(MAX_ACTIONS + 1)))
    out = tmp_path / "m.yaml"
    for argv in ([demo, "-o", out], [demo]):
        rc = main(["learn", *map(str, argv)])
        captured = capsys.readouterr()
        assert rc == 2 and captured.out == ""
        where = str(out) if "-o" in argv else "<stdout>"
        assert (f"{where}, field 'summary.longest': not written, it would not load: must be at most "
                f"10000, got 10001") in captured.err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.txt"]


# --- issue 23: every OS error is exit 2 naming the path; a closed pipe; Ctrl-C ---------------
TCG_BT = str(Path(sys.executable).with_name("tcg-bt"))


@pytest.mark.parametrize("kind", ["empty", "device", "too_long", "under_a_file", "missing", "link"])
def test_a_plot_path_that_cannot_be_written_is_exit_2_before_the_run(tmp_path, capsys, kind):
    pytest.importorskip("matplotlib")
    (tmp_path / "f").write_text("keep me")
    (tmp_path / "l.png").symlink_to(tmp_path / "f")
    path, says = {
        "empty": ("", "field '--plot': an empty file name"),
        "device": ("/dev/null", "/dev/null, field '--plot': cannot write plot: it is a device; "
                                "refusing to replace it"),
        "too_long": (str(tmp_path / ("x" * 300 + ".png")), "field '--plot': cannot write plot: "
                                                           "File name too long"),
        "under_a_file": (str(tmp_path / "f" / "p.png"), f"{tmp_path / 'f' / 'p.png'}, field '--plot': "
                                                        "cannot write plot: Not a directory"),
        "missing": (str(tmp_path / "no" / "p.png"), "field '--plot': the folder does not exist"),
        "link": (str(tmp_path / "l.png"), f"{tmp_path / 'l.png'}, field '--plot': cannot write plot: "
                                          "it is a symbolic link; refusing to replace it"),
    }[kind]
    for extra in ([], ["--curve"]):
        assert main(["experiments", "--quick", "--no-progress", *extra, "--plot", path]) == 2
        captured = capsys.readouterr()
        assert says in captured.err and "rows in" not in captured.err and captured.out == ""
        assert captured.err.count("\n") == 1
    assert (tmp_path / "f").read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f", "l.png"]


def test_the_curve_plot_is_written_atomically(tmp_path, monkeypatch):
    """`experiments --curve --plot` writes as `--plot` does: an OS error is an InputError
    naming the file, nothing half-written."""
    pytest.importorskip("matplotlib")
    import tempfile
    from tcg_bt.programs.curve import plot_curve

    def read_only(*a, **k):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    monkeypatch.setattr(tempfile, "mkstemp", read_only)
    with pytest.raises(InputError, match=f"cannot write plot: {os.strerror(errno.EROFS)}"):
        plot_curve([], tmp_path / "c.png")
    assert list(tmp_path.iterdir()) == []


def test_learn_into_a_folder_that_is_not_writable_is_exit_2_before_reading(tmp_path, capsys,
                                                                           monkeypatch):
    folder = _demos(tmp_path / "demos")
    ro = tmp_path / "ro"
    ro.mkdir()
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode, *a, **k:   # as without permission (root)
                        False if os.fspath(p) == str(ro) and mode & os.W_OK else real(p, mode, *a, **k))
    rc, err = _learn(capsys, folder, "--transitions", T, "-o", ro / "m.yaml")
    assert rc == 2 and err == f"tcg-bt learn: error: {ro / 'm.yaml'}, field '-o': the folder is not writable\n"
    assert list(ro.iterdir()) == []


def test_replay_of_a_folder_that_cannot_be_read_is_exit_2(tmp_path, capsys, monkeypatch):
    folder = _demos(tmp_path / "demos")
    real = os.scandir

    def scandir(path="."):                  # as for a folder without read permission (root)
        if os.fspath(path) == str(folder):
            raise PermissionError(errno.EACCES, "Permission denied", str(folder))
        return real(path)

    monkeypatch.setattr(os, "scandir", scandir)
    assert main(["replay", str(MODEL), str(folder)]) == 2
    captured = capsys.readouterr()
    assert captured.err == f"tcg-bt replay: error: {folder}: cannot read folder: Permission denied\n"
    assert captured.out == ""


def test_an_os_error_no_command_names_is_exit_2_with_the_path_and_the_reason(capsys, monkeypatch):
    import tcg_bt.model

    def failing(path, *a, **k):
        raise OSError(errno.EIO, os.strerror(errno.EIO), str(path))

    monkeypatch.setattr(tcg_bt.model, "load", failing)
    assert main(["show", "/somewhere/m.yaml"]) == 2
    assert capsys.readouterr().err == f"tcg-bt show: error: /somewhere/m.yaml: {os.strerror(errno.EIO)}\n"


def test_stdout_closed_by_its_reader_ends_quietly(capsys, monkeypatch):
    """`tcg-bt show M | head`: exit 141 (128 + SIGPIPE, as a shell reports a Unix tool
    killed by it), nothing on stderr."""
    from tcg_bt.programs.cli import BROKEN_PIPE

    class Closed:
        encoding = "utf-8"

        def write(self, text):
            raise BrokenPipeError(errno.EPIPE, os.strerror(errno.EPIPE))

        def flush(self):
            raise BrokenPipeError(errno.EPIPE, os.strerror(errno.EPIPE))

    monkeypatch.setattr(sys, "stdout", Closed())
    assert main(["show", str(MODEL)]) == BROKEN_PIPE == 141
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("argv", [["show", str(MODEL)], ["show", str(MODEL), "--dot"],
                                  ["soak", "--n", "20"]])
def test_a_closed_pipe_is_no_traceback_in_a_real_process(argv):
    proc = subprocess.Popen([TCG_BT, *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()         # the reader is gone before anything is written
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141
    assert "Traceback" not in err and "Exception ignored" not in err and "BrokenPipe" not in err


def _interrupt_after(argv, ready, timeout=120):
    """Start `tcg-bt ARGV`, send SIGINT once `ready(stderr line)` (or a number of seconds)."""
    import signal
    proc = subprocess.Popen([TCG_BT, *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    lines = []
    if callable(ready):
        for line in proc.stderr:
            lines.append(line)
            if ready(line):
                break
    else:
        time.sleep(ready)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, "".join(lines) + err, out


def test_ctrl_c_in_a_long_command_exits_130_with_one_line():
    rc, err, _ = _interrupt_after(["soak", "--n", "100000"], 1.5)     # sessions running by then
    assert rc == 130
    assert err.splitlines()[-1] in ("tcg-bt soak: interrupted", "tcg-bt: interrupted"), err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err


@pytest.mark.parametrize("delay", [0.6, 2.0])
def test_ctrl_c_in_experiments_exits_130_with_one_line(delay):
    """Whenever it comes: while the package loads (before main) or in the run."""
    rc, err, out = _interrupt_after(["experiments", "--no-progress"], delay)
    assert rc == 130 and out == ""
    assert err.splitlines()[-1] in ("tcg-bt experiments: interrupted", "tcg-bt: interrupted"), err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err


def test_ctrl_c_while_the_package_loads_exits_130_with_one_line():
    """A Ctrl-C before main() runs (the command line's own imports): as main's."""
    code = textwrap.dedent("""
        import sys
        sys.argv[0] = "/usr/bin/tcg-bt"
        class Interrupt:
            def find_spec(self, name, path=None, target=None):
                if name == "tcg_bt.errors":
                    raise KeyboardInterrupt
        sys.meta_path.insert(0, Interrupt())
        from tcg_bt.programs.cli import main
        sys.exit(main())
    """)
    proc = subprocess.run([sys.executable, "-c", code, "show", str(MODEL)], capture_output=True,
                          text=True, timeout=60)
    assert (proc.returncode, proc.stderr, proc.stdout) == (130, "tcg-bt: interrupted\n", "")


def test_ctrl_c_in_main_is_130_and_one_line(capsys, monkeypatch):
    import signal
    import tcg_bt.model
    from tcg_bt.programs.cli import INTERRUPTED

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(tcg_bt.model, "load", interrupted)
    handler = signal.getsignal(signal.SIGINT)
    assert main(["show", str(MODEL)]) == INTERRUPTED == 130
    assert capsys.readouterr().err == "tcg-bt show: interrupted\n"
    assert signal.getsignal(signal.SIGINT) is handler      # given back to an in-process caller


# --- issue 23: what a demonstration folder is read for ------------------------------------------
def _model_of(capsys, *argv) -> tuple[dict, str]:
    """The model learned (without the paths it names) and what learn said besides learning's
    own warnings."""
    import yaml
    rc = main(["learn", *map(str, argv), "--transitions", T])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    model = yaml.safe_load(captured.out)
    model["summary"].pop("sources", None)
    return model, "".join(line for line in captured.err.splitlines(True)
                          if not line.startswith("warning: "))


def test_a_folder_reads_only_demonstration_files(tmp_path, capsys):
    folder = _demos(tmp_path / "demos")
    plain, _ = _model_of(capsys, folder)
    (folder / "README.md").write_text("# these are the demonstrations of ...\n")
    (folder / "object_naming_000.txt.bak").write_text("COMMAND_0_s 0.0\nCOMMAND_0_e 1.0\n")
    (folder / "notes").write_text("not a demonstration")
    (folder / "sub").mkdir()
    (folder / "sub" / "x.csv").write_text("a,b\n")
    model, err = _model_of(capsys, folder)
    assert model == plain and err == ""
    model, err = _model_of(capsys, folder, "-v")
    assert model == plain
    says = "not a demonstration file (names end in .txt, .yaml, .yml)"
    assert err == "".join(f"tcg-bt learn: skipped {folder / n}: {says}\n" for n in
                          ["README.md", "notes", "object_naming_000.txt.bak", "sub/x.csv"]) or \
        sorted(err.splitlines()) == sorted(f"tcg-bt learn: skipped {folder / n}: {says}" for n in
                                           ["README.md", "notes", "object_naming_000.txt.bak", "sub/x.csv"])
    rc, err = _learn(capsys, folder / "notes", "--transitions", T)
    assert rc == 2 and "notes, line 1: expected 'LABEL_k_s TIME'" in err    # given: read as text


def test_a_folder_without_demonstration_files_is_exit_2(tmp_path, capsys):
    folder = tmp_path / "demos"
    folder.mkdir()
    (folder / "README.md").write_text("nothing here\n")
    rc, err = _learn(capsys, folder, "--transitions", T)
    assert rc == 2 and err == (f"tcg-bt learn: error: {folder}: folder holds no demonstration files "
                               "(names ending in .txt, .yaml, .yml); 1 other file(s) skipped, such as "
                               "'README.md'\n")


def test_a_file_given_twice_is_read_once_with_a_warning(tmp_path, capsys):
    folder = _demos(tmp_path / "demos")
    one = folder / "object_naming_001.txt"
    plain, _ = _model_of(capsys, folder)
    model, err = _model_of(capsys, folder, one)
    assert model == plain
    assert err == f"tcg-bt learn: warning: {one}: given twice: read once\n"
    model, err = _model_of(capsys, one, folder)
    assert err == f"tcg-bt learn: warning: {one}: given twice: read once\n"
    again = Path(str(folder) + "/")
    model, err = _model_of(capsys, folder, again)
    assert model == plain and err.count("given twice: read once") == 3
    # a link (symbolic or hard) to a file already listed: the same file
    link = tmp_path / "link.txt"
    link.symlink_to(one)
    hard = tmp_path / "hard.txt"
    os.link(folder / "object_naming_002.txt", hard)
    model, err = _model_of(capsys, folder, link, hard)
    assert model == plain
    assert err == (f"tcg-bt learn: warning: {link}: the same file as {one}: read once\n"
                   f"tcg-bt learn: warning: {hard}: the same file as {folder / 'object_naming_002.txt'}: "
                   "read once\n")
    # a copy is another file: read
    copy = tmp_path / "copy.txt"
    copy.write_text(one.read_text())
    model, err = _model_of(capsys, folder, copy)
    assert err == "" and model["summary"]["demonstrations"] == 4


def test_replay_and_the_library_read_a_file_given_twice_once(tmp_path, capsys):
    import warnings
    from tcg_bt.demonstrations import ListingWarning
    folder = _demos(tmp_path / "demos")
    one = folder / "object_naming_000.txt"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        demos, _ = read_demonstrations([folder, one], TRANSITIONS["object_naming"])
    assert len(demos) == 3
    assert [str(w.message) for w in caught if w.category is ListingWarning] == \
        [f"{one}: given twice: read once"]
    assert main(["replay", str(MODEL), str(folder), str(one)]) == 0
    captured = capsys.readouterr()
    assert f"tcg-bt replay: warning: {one}: given twice: read once\n" == captured.err
    assert "/3 sessions" in captured.out


def test_the_same_big_folder_twice_is_warned_about_in_ten_lines(tmp_path, capsys):
    folder = _demos(tmp_path / "demos", 14)
    _, err = _model_of(capsys, folder, folder)
    lines = err.splitlines()
    assert len(lines) == 11 and lines[-1] == "tcg-bt learn: warning: 4 more file(s) given twice, each read once"


# --- issue 23: terminals that are not UTF-8 -----------------------------------------------------
ASCII_ENVS = {"ascii": {"PYTHONIOENCODING": "ascii"},
              "C": {"LC_ALL": "C", "LANG": "C", "PYTHONCOERCECLOCALE": "0", "PYTHONUTF8": "0",
                    "PYTHONIOENCODING": ""}}


@pytest.mark.parametrize("env", list(ASCII_ENVS))
@pytest.mark.parametrize("argv", [["run", "object_naming", "--max-time", "30"],
                                  ["run", "object_naming", "--max-time", "30", "--ascii"],
                                  ["show", str(MODEL)], ["show", str(MODEL), "--dot"]])
def test_an_ascii_terminal_gets_ascii(env, argv):
    environ = {k: v for k, v in os.environ.items() if not k.startswith(("LC_", "PYTHONIO"))}
    environ.update(ASCII_ENVS[env])
    proc = subprocess.run([TCG_BT, *argv], capture_output=True, env=environ, timeout=120)
    assert proc.returncode == 0, proc.stderr.decode(errors="replace")
    proc.stdout.decode("ascii")         # nothing else
    assert proc.stderr == b""
    if argv[0] == "run":
        assert b"--- t=0.0s ---" in proc.stdout and b"[o] tcg" in proc.stdout


def test_labels_beyond_ascii_are_escaped_on_an_ascii_terminal(tmp_path):
    demo = tmp_path / "d.txt"
    demo.write_text("GR\u00dcSS_0_s 0.0\nGR\u00dcSS_0_e 1.0\nANTWORT_0_s 1.2\nANTWORT_0_e 1.5\n"
                    "ENDE_0_s 2.0\nENDE_0_e 3.0\n", encoding="utf-8")
    model = tmp_path / "m.yaml"
    assert main(["learn", str(demo), "--transitions", "ANTWORT", "-o", str(model)]) == 0
    environ = dict(os.environ, PYTHONIOENCODING="ascii")
    for extra in ([], ["--dot"]):
        proc = subprocess.run([TCG_BT, "show", str(model), *extra], capture_output=True,
                              env=environ, timeout=60)
        assert proc.returncode == 0 and proc.stderr == b""
        assert "GR\\xdcSS" in proc.stdout.decode("ascii")


def test_run_scripted_refuses_a_start_that_is_not_finite():
    """A clock at NaN never reaches a deadline: the run would never end (issue 23)."""
    import py_trees
    from tcg_bt import load_model
    from tcg_bt.bt import TCGSelector
    from tcg_bt.clock import SimClock
    from tcg_bt.testing import run_scripted
    m = load_model(ROOT / "tcg_bt" / "models" / "handover.yaml")
    leaves = {a: py_trees.behaviours.Success(a) for a in m.actions}
    for start in (float("nan"), float("inf"), -float("inf")):
        with pytest.raises(ValueError, match="a simulated time must be finite"):
            run_scripted(lambda m, c: TCGSelector("tcg", m, leaves), m, "", start=start)
    clock = SimClock(0.0)
    for bad in (lambda: clock.set(float("nan")), lambda: clock.advance(float("nan")),
                lambda: clock.advance(float("inf"))):
        with pytest.raises(ValueError):
            bad()
    assert clock.now() == 0.0


def test_run_with_recorded_humans_lists_only_responses_that_happened(tmp_path, capsys):
    """`run --human FILE`: a response recorded at 100 s in a session that ended at 45 s is not
    listed (issue 23: it was, and 499,999 for a two-action session)."""
    rec = tmp_path / "h.txt"
    rec.write_text("PICK_0_s 0.0\nPICK_0_e 2.0\nINS_0_s 100.0\nINS_0_e 101.0\n")
    assert main(["run", "packaging", "--human", str(rec), "--quiet"]) == 0
    out = capsys.readouterr().out
    end = float(out.split(" s simulated")[0].rsplit(" ", 1)[1])
    assert end < 100 and "human responses" not in out, out
