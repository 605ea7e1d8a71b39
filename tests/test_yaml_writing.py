"""tcg_bt.yaml_writing: the bytes of `yaml.dump(sort_keys=False, default_flow_style=None)`,
never an alias, names that are not UTF-8 escaped."""
import yaml

from tcg_bt.yaml_writing import dump_yaml


def test_plain_data_is_written_as_the_safe_dumper_writes_it():
    shared = {"x": 1}
    d = {"a": [1, 2.5, "t", None, True, float("inf")], "b": {"c": [shared, shared], "d": []},
         "e": "1.5", "f": 1e20, "g": [[1, 2], {"h": "i"}]}
    text = dump_yaml(d)
    assert text == yaml.dump(d, Dumper=_NoAliases, sort_keys=False, default_flow_style=None, width=100)
    assert "&" not in text and yaml.safe_load(text) == d


def test_a_name_that_is_not_utf8_is_written_with_backslash_escapes():
    name = b"x\xff.txt".decode("utf-8", "surrogateescape")
    assert yaml.safe_load(dump_yaml({"sources": [name]})) == {"sources": ["x\\xff.txt"]}


class _NoAliases(yaml.SafeDumper):
    def ignore_aliases(self, data):
        return True
