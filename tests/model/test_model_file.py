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
