"""Learning from rosbag2 recordings (written here with rosbags; no ROS install needed)."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rosbags")

from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from sim_humans.operator import TRANSITIONS, generate, write_set  # noqa: E402
from tcg_bt import InputError, learn, read_demonstrations  # noqa: E402
from tcg_bt.model import loads, to_dict  # noqa: E402
from tcg_bt.ros.bags import read_bags, write_bag  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
STORE = get_typestore(Stores.ROS2_JAZZY)
STRING = "std_msgs/msg/String"


def _without_sources(model):
    d = to_dict(model)
    d["summary"].pop("sources")      # file paths vs bag paths: the only difference allowed
    return d


@pytest.mark.parametrize("task", ["object_naming", "packaging"])
@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_bag_learns_the_same_model_as_files(tmp_path, task, storage):
    demos = generate(task, 60, seed=1)
    write_set(demos, tmp_path / "files")
    file_demos, file_trans = read_demonstrations([tmp_path / "files"], TRANSITIONS[task])
    write_bag(tmp_path / "bag", demos, storage=storage)
    bag_demos, bag_trans = read_bags([tmp_path / "bag"], session_topic="/session")
    assert bag_trans == file_trans == set(TRANSITIONS[task])
    assert [d.name for d in bag_demos] == [d.name for d in demos]
    by_name = {d.name: d for d in file_demos}
    for d in bag_demos:
        assert d.actions == by_name[d.name].actions
    assert _without_sources(learn(bag_demos, bag_trans)) == \
        _without_sources(learn(file_demos, file_trans))


def test_one_bag_per_demonstration_and_cli(tmp_path):
    demos = generate("object_naming", 12, seed=3)
    bags = [write_bag(tmp_path / d.name, [d], session_topic=None,
                      storage="mcap" if i % 2 else "sqlite3") for i, d in enumerate(demos)]
    write_set(demos, tmp_path / "files")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    from_bags = subprocess.run([sys.executable, "-m", "tcg_bt.programs.cli", "learn", "--bag", *map(str, bags)],
                               capture_output=True, text=True, env=env, cwd=tmp_path)
    assert from_bags.returncode == 0, from_bags.stderr
    from_files = subprocess.run([sys.executable, "-m", "tcg_bt.programs.cli", "learn", str(tmp_path / "files"),
                                 "--transitions", "CORRECT,INCORRECT"],
                                capture_output=True, text=True, env=env, cwd=tmp_path)
    assert from_files.returncode == 0, from_files.stderr
    assert _without_sources(loads(from_bags.stdout)) == _without_sources(loads(from_files.stdout))
    names = [d.name for d in read_bags(bags)[0]]
    assert names == [d.name for d in demos]


def _bag(path, messages, storage=StoragePlugin.SQLITE3, types=None):
    """messages: (seconds, topic, data); data None writes nothing but the topic."""
    types = types or {}
    with Writer(path, version=9, storage_plugin=storage) as w:
        conns = {}
        for _, topic, _ in messages:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, types.get(topic, STRING), typestore=STORE)
        for t, topic, data in messages:
            msgtype = types.get(topic, STRING)
            if msgtype == STRING:
                raw = STORE.serialize_cdr(STORE.types[STRING](data=data), STRING)
            else:
                raw = STORE.serialize_cdr(data, msgtype)
            w.write(conns[topic], int(t * 1e9), raw)
    return path


def test_level_style_details(tmp_path):
    """Repeats continue an action, a new label ends the previous one, explicit events work,
    markers split sessions and name them, the end of the bag closes what is open."""
    R, H, S = "/robot/action", "/human/action", "/session"
    bag = _bag(tmp_path / "b", [
        (100.0, S, "first"),
        (100.5, R, "COMMAND"), (101.0, R, "COMMAND"), (102.5, R, ""),
        (103.0, H, "+INCORRECT"), (103.6, H, "-INCORRECT"),
        (104.0, R, "PROMPT"), (107.0, R, "REWARD"), (108.0, R, ""),
        (110.0, S, ""),
        (111.0, R, "COMMAND"), (112.0, H, "CORRECT"), (113.0, R, "REWARD"), (113.5, H, ""),
        (114.0, R, "COMMAND"),
    ])
    demos, trans = read_bags([bag], session_topic=S)
    assert trans == {"INCORRECT", "CORRECT"}
    assert [d.name for d in demos] == ["first", "b_001"]
    first = [(a.label, a.start, a.end, a.transition) for a in demos[0].actions]
    assert first == [("COMMAND", 0.0, 2.0, False), ("INCORRECT", 2.5, 3.1, True),
                     ("PROMPT", 3.5, 6.5, False), ("REWARD", 6.5, 7.5, False)]
    second = [(a.label, a.start, a.end, a.index) for a in demos[1].actions]
    assert second == [("COMMAND", 0.0, 2.0, 0), ("CORRECT", 1.0, 2.5, 0), ("REWARD", 2.0, 3.0, 0),
                      ("COMMAND", 3.0, 3.0, 1)]


@pytest.mark.parametrize("messages, kwargs, message", [
    ([(1.0, "/other", "X")], {}, "no robot topic '/robot/action'"),
    ([(1.0, "/robot/action", "A"), (2.0, "/robot/action", "")], {}, "no bag has the human topic"),
    ([(1.0, "/robot/action", "A"), (1.5, "/human/action", "-B")], {}, "offset of B"),
    ([(1.0, "/robot/action", "A b"), (1.5, "/human/action", "")], {}, "not a valid action label"),
    ([(1.0, "/robot/action", "A"), (1.5, "/human/action", "")], {"session_topic": "/s"},
     "no session topic '/s'"),
    ([(1.0, "/robot/action", "A"), (1.5, "/human/action", "")], {"transitions": ["ZZZ"]},
     "'ZZZ' never occurs"),
    ([(1.0, "/robot/action", "A"), (1.5, "/human/action", "A"), (2.0, "/human/action", "")], {},
     "is a transition"),
    ([(1.0, "/robot/action", ""), (1.5, "/human/action", "")], {}, "no actions on /robot/action"),
])
def test_bad_bags_name_what_is_wrong(tmp_path, messages, kwargs, message):
    bag = _bag(tmp_path / "bad", messages)
    with pytest.raises(InputError, match=message) as exc:
        read_bags([bag], **kwargs)
    assert str(bag) in str(exc.value) or "field" in str(exc.value)


def test_wrong_type_and_missing_bag(tmp_path):
    Int = STORE.types["std_msgs/msg/Int32"]
    bag = _bag(tmp_path / "t", [(1.0, "/robot/action", Int(data=3)), (1.0, "/human/action", "")],
               types={"/robot/action": "std_msgs/msg/Int32"})
    with pytest.raises(InputError, match="expected std_msgs/msg/String"):
        read_bags([bag])
    with pytest.raises(InputError, match="no such bag"):
        read_bags([tmp_path / "nope"])
    (tmp_path / "junk").mkdir()
    with pytest.raises(InputError, match="cannot read bag"):
        read_bags([tmp_path / "junk"])


def test_cli_bad_bag_exits_2(tmp_path):
    r = subprocess.run([sys.executable, "-m", "tcg_bt.programs.cli", "learn", "--bag", str(tmp_path / "nope")],
                       capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 2 and "no such bag" in r.stderr and not r.stdout
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
@pytest.mark.parametrize("damage, message", [
    ("truncated to 90 %", "cannot read "),
    ("truncated to 10 %", "cannot read bag: "),
    ("emptied", "cannot read bag: "),
    ("data file removed", "cannot read bag: Some database files are missing"),
    ("metadata not YAML", "cannot read bag: Could not load YAML from "),
    ("metadata without its keys", "cannot read bag: A metadata key is missing"),
])
def test_a_damaged_bag_is_one_line_naming_it(tmp_path, storage, damage, message):
    """issue 23: truncated, emptied or half-described bags (each storage) are an InputError of
    one line naming the bag, never a traceback nor a demonstration learned from part of it."""
    bag = write_bag(tmp_path / "bag", generate("object_naming", 3, seed=1), storage=storage)
    data = next(f for f in bag.iterdir() if f.name != "metadata.yaml")
    raw = data.read_bytes()
    if damage.startswith("truncated"):
        data.write_bytes(raw[:len(raw) * int(damage.split()[2]) // 100])
    elif damage == "emptied":
        data.write_bytes(b"")
    elif damage == "data file removed":
        data.unlink()
    elif damage == "metadata not YAML":
        (bag / "metadata.yaml").write_text("[")
    else:
        (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 9}\n")
    with pytest.raises(InputError, match=message) as exc:
        read_bags([bag], session_topic="/session")
    text = str(exc.value)
    assert text.startswith(str(bag)) and "\n" not in text, text
