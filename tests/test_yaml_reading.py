"""tcg_bt.yaml_reading: a document's data built from the parser's events (no node graph of
the whole document), the same data and errors as the safe loader, with the limits."""
import pytest
import yaml

from sim_humans.operator import TRANSITIONS, generate, write_set
from tcg_bt import read_demonstrations, yaml_reading
from tcg_bt.errors import InputError
from tcg_bt.limits import MAX_MERGED
from tcg_bt.yaml_reading import load_yaml

YAML_SAME_AS_SAFE_LOAD = [
    "a: 1", "!!set {a: 1}", "!!omap [{a: 1}, {b: 2}]", "!!pairs [{a: 1}, {a: 2}]",
    "a: &a {x: 1, y: 2}\nb: {<<: *a, y: 3}", "a: &a {x: 1}\nb: &b {x: 2, z: 1}\nc: {<<: [*a, *b]}",
    "x: [1.5, -2.0, .5, -.5, 1e5, 1.0e+5, 0x1f, 017, 1_000, .inf, 2001-12-14, yes, No, ~, null, '', \"3\"]",
    "", "---\n...", "a: !!str 1", "a: !!int '12'", "a: !!float 1", "a: !!binary aGVsbG8=",
    "[a, {b: [c, {d: e}]}]", "a: &x [1]\nb: *x", "? !!merge foo\n: {a: 1}", "&x a: *x",
    "a: &s text\nb: *s\nc: [*s, *s]", "\ufeffa: 1", "a: |\n  two\n  lines\n", "a: -0",
]
YAML_ERRORS = [
    ("a: *x", 1, "found undefined alias"),
    ("a: &x 1\nb: &x 2", 2, "second occurrence"),
    ("!!timestamp [1]", 1, "expected a scalar node, but found sequence"),
    ("a: =", 1, "could not determine a constructor for the tag 'tag:yaml.org,2002:value'"),
    ("--- 1\n--- 2", 2, "but found another document"),
    ("? [1]\n: 2", 1, "a mapping key must be a scalar"),
    ("a: !foo 1", 1, "could not determine a constructor for the tag '!foo'"),
    ("<<: 1", 1, "expected a mapping or list of mappings for merging, but found scalar"),
    ("a: {<<: [1]}", 1, "expected a mapping for merging, but found scalar"),
    ("a: 1\nb: 2\na: 3", 3, "duplicate key 'a' (first on line 1)"),
    ("1: x\n1.0: y", 2, "duplicate key '1.0' (first on line 1)"),
    ("a: 12345678901234567", 1, "integer of 17 digits (at most 15)"),
    ("a: &x [*x]", 1, "recursive alias"),
    ("!!omap {a: 1}", 1, "expected a sequence, but found mapping"),
    ("a: !!seq {b: 1}", 1, "expected a sequence node, but found mapping"),
    ("a: !!python/object x", 1, "could not determine a constructor for the tag"),
    ("- <<", 1, "could not determine a constructor for the tag 'tag:yaml.org,2002:merge'"),
    ("a: b: c", 1, "mapping values are not allowed in this context"),
    ("&m <<: {x: 1}\nb: *m", 1, "could not determine a constructor for the tag 'tag:yaml.org,2002:merge'"),
    ("a: &m {k: 1}\n" + "".join(f"b{i}: {{<<: *m}}\n" for i in range(3)), None, None),   # fine
]


@pytest.mark.parametrize("text", YAML_SAME_AS_SAFE_LOAD)
def test_yaml_from_events_is_the_safe_loaders_data(text):
    assert repr(load_yaml(text, "f.yaml")) == repr(yaml.load(text, Loader=yaml.CSafeLoader))


@pytest.mark.parametrize("text,line,problem", YAML_ERRORS, ids=[c[2] or "merges" for c in YAML_ERRORS])
def test_yaml_from_events_gives_the_safe_loaders_errors_with_the_line(text, line, problem):
    if problem is None:
        assert load_yaml(text, "f.yaml")["b2"] == {"k": 1}
        return
    with pytest.raises(InputError) as info:
        load_yaml(text, "f.yaml")
    assert info.value.line == line and problem in info.value.reason, info.value


def test_merge_keys_copy_a_bounded_number_of_entries():
    big = "{" + ", ".join(f"k{i}: {i}" for i in range(MAX_MERGED // 8 + 1)) + "}"
    text = f"a: &m {big}\n" + "".join(f"b{i}: {{<<: *m}}\n" for i in range(8))
    with pytest.raises(InputError, match=f"merge keys copy more than {MAX_MERGED} entries"):
        load_yaml(text, "f.yaml")


def test_yaml_from_events_reads_any_data_the_dumper_writes():
    """Random nested data, written block and flow style, reads back equal (as the safe loader)."""
    from hypothesis import given, settings
    from hypothesis import strategies as st
    scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**15 + 1, 10**15 - 1),
                        st.floats(allow_nan=False), st.text(max_size=12))
    data = st.recursive(scalars, lambda inner: st.one_of(
        st.lists(inner, max_size=5), st.dictionaries(st.one_of(st.text(max_size=6), st.integers(-10**15 + 1, 10**15 - 1)),
                                                     inner, max_size=5)), max_leaves=40)

    @settings(max_examples=300, deadline=None)
    @given(data, st.sampled_from([None, True, False]))
    def check(value, flow):
        text = yaml.safe_dump(value, default_flow_style=flow)
        assert load_yaml(text, "f.yaml") == yaml.load(text, Loader=yaml.CSafeLoader) == value
    check()


def test_big_files_still_load_fast(tmp_path):
    """Not a timing assertion: the C parser is used for demonstrations too (no pure-Python YAML)."""
    assert yaml_reading._Base is getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    demos = generate("object_naming", 200, seed=1)
    write_set(demos, tmp_path / "y", fmt="yaml", transitions=TRANSITIONS["object_naming"])
    got, _ = read_demonstrations([tmp_path / "y"], TRANSITIONS["object_naming"])
    assert len(got) == 200
