"""tcg_bt.yaml_written: a document as written, each collection handed over as it ends."""
import math

import pytest

from tcg_bt.errors import InputError
from tcg_bt.yaml_reading import YAMLLimitError
from tcg_bt.yaml_written import Quoted, Tagged, Written, load_written, written_value


def test_scalars_are_their_text_and_collections_come_as_they_end_with_their_paths():
    seen = []

    def make(path, w):
        seen.append((path, w.mapping, w.line))
        return [x for x in w.items]

    root, line = load_written("a: [1, '2', !!int 3]\nb:\n  c: {d: null}\n", "f.yaml", make)
    assert line == 1
    assert seen == [(("a",), False, 1), (("b", "c"), True, 3), (("b",), True, 3), ((), True, 1)]
    a = dict(root)["a"]
    assert a == ["1", "2", "3"] and [x.__class__ for x in a] == [str, Quoted, Tagged]
    assert a[2].tag == "tag:yaml.org,2002:int"


def test_lines_of_items_keys_and_values():
    w, _ = load_written("k:\n  - x\n  -\n    y\nz: 1\n", "f.yaml", lambda path, w: w)
    assert isinstance(w, Written) and list(w.lines) == [1, 5] and list(w.value_lines) == [2, 5]
    inner = w.items[0][1]
    assert list(inner.lines) == [2, 4]


@pytest.mark.parametrize("text,expected", [("2.5", 2.5), ("0x10", 16), ("1_000", 1000),
                                           ("null", None), ("yes", True), ("nan", "nan")])
def test_written_value_reads_a_plain_scalar_as_yaml_does(text, expected):
    assert written_value(text) == expected


def test_written_value_of_quoted_tagged_nan_and_too_many_digits():
    assert written_value(Quoted("2.5")) == "2.5"
    tagged = Tagged("7")
    tagged.tag = "tag:yaml.org,2002:float"
    assert written_value(tagged) == 7.0
    assert math.isnan(written_value(".nan"))
    with pytest.raises(YAMLLimitError, match="integer of 16 digits"):
        written_value("1" * 16)


def test_the_alias_limits_hold_and_errors_name_the_line():
    bomb = "a: &a [x, x]\n" + "".join(f"b{i}: [*a, *a, *a, *a, *a, *a, *a, *a]\n" for i in range(9))
    with pytest.raises(InputError, match="more than 64 alias references") as err:
        load_written(bomb, "f.yaml", lambda path, w: w)
    assert err.value.line == 10          # the 65th alias: the first of b8
    with pytest.raises(InputError, match="recursive alias"):
        load_written("a: &x [*x]\n", "f.yaml", lambda path, w: w)
    with pytest.raises(InputError, match="but found another document"):
        load_written("--- 1\n--- 2\n", "f.yaml", lambda path, w: w)
    assert load_written("", "f.yaml", lambda path, w: w) == (None, None)
