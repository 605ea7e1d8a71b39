from pathlib import Path

import pytest

from tcg_bt import ModelError, learn, load_model, save_model
from tcg_bt.model import dumps
from tests.toy import fig2_demos


def test_order_independent_and_round_trip(tmp_path):
    demos = fig2_demos()
    m1, m2 = learn(demos, ["x"]), learn(list(reversed(demos)), ["x"])
    assert m1 == m2 and dumps(m1) == dumps(m2)
    save_model(m1, tmp_path / "m.yaml")
    assert load_model(tmp_path / "m.yaml") == m1
    assert not (tmp_path / "m.yaml.tmp").exists()


def test_wrong_version_and_corrupt_files(tmp_path):
    m = learn(fig2_demos(), ["x"])
    text = dumps(m)
    p = tmp_path / "m.yaml"
    p.write_text(text.replace("format: tcg-bt/1", "format: tcg-bt/99"))
    with pytest.raises(ModelError, match="unsupported model format 'tcg-bt/99'") as err:
        load_model(p)
    assert str(p) in str(err.value)
    p.write_text("format: tcg-bt/1\nnodes: [\n")
    with pytest.raises(ModelError, match="corrupt model file"):
        load_model(p)
    p.write_text(text.replace("duration: 2.0", "duration: fast", 1))
    with pytest.raises(ModelError, match="nodes.A.duration"):
        load_model(p)
    with pytest.raises(ModelError, match="cannot read model"):
        load_model(tmp_path / "missing.yaml")


def test_decides_round_trip_and_are_left_out_where_there_are_none(tmp_path):
    from tests.policy.test_session import _handover
    m = _handover()
    save_model(m, tmp_path / "m.yaml")
    back = load_model(tmp_path / "m.yaml")
    assert back == m and back.nodes["OFFER"].decides == m.nodes["OFFER"].decides != {}
    text = (tmp_path / "m.yaml").read_text()
    assert text.count("decides") == 1            # OFFER's; the nodes that wait have none


def test_a_big_model_loads_from_its_file_piece_by_piece_as_from_its_text(tmp_path):
    """`load` reads the file in pieces as libyaml asks (never the bytes whole): the same model
    as `loads` of the text, labels whose UTF-8 bytes the pieces cut included."""
    from tcg_bt.demonstrations import Demonstration
    from tcg_bt.model import load, loads
    long = lambda label: label if label == "x" else label + "Ö€𝄞" * 400     # noqa: E731
    demos = [Demonstration(d.name, [a._replace(label=long(a.label)) for a in d.actions])
             for d in fig2_demos()]
    text = dumps(learn(demos, ["x"]))
    assert len(text.encode()) > 3 * 16384
    path = tmp_path / "m.yaml"
    path.write_text(text, encoding="utf-8")
    assert load(path) == loads(text)


def test_a_model_not_utf8_past_the_first_piece_names_the_offset_and_the_line(tmp_path):
    from tcg_bt.errors import ModelError
    from tcg_bt.model import load
    path = tmp_path / "m.yaml"
    path.write_bytes(b"format: tcg-bt/1\n" + b"# padding\n" * 4000 + b"x: \xff\n")
    with pytest.raises(ModelError) as err:
        load(path)
    assert (err.value.reason, err.value.line) == ("not UTF-8 text: byte 0xff at offset 40020", 4002)


def test_a_model_is_read_with_its_table_counts_shared_and_its_edges_in_slots(tmp_path):
    """`load` of a model: the same model as from the plain data, equal table counts one object."""
    import yaml
    from tcg_bt.model import from_dict, load
    src = Path(__file__).resolve().parents[2] / "tcg_bt" / "models" / "object_naming.yaml"
    m = load(src)
    assert m == from_dict(yaml.safe_load(src.read_text()))
    counts = [c for g in m.groups for t in g.tables for c in t.counts.values()]
    assert len({id(c) for c in counts}) == len({tuple(c.items()) for c in counts})
