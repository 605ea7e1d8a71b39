"""Edits of nested plain data (a model or statistics block as loaded from YAML), shared by
the property tests that set fields of real files to any value and the tests of the checks
that refuse them."""
import copy

import pytest


def set_at(path, value):
    """An edit that sets the value at `path` (dict keys, list indices) of the data it is given."""
    def edit(d):
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = value
    return edit


def refusal(check, d, edit, error):
    """The `error` that `check` raises on a copy of `d` edited by `edit`."""
    d = copy.deepcopy(d)
    edit(d)
    with pytest.raises(error) as err:
        check(d)
    return err.value


def paths(d, prefix=()):
    """Every key path into `d` (dicts by key, lists by index), parents before children."""
    if isinstance(d, dict):
        items = d.items()
    elif isinstance(d, list):
        items = enumerate(d)
    else:
        return
    for k, v in items:
        yield prefix + (k,)
        yield from paths(v, prefix + (k,))


def apply_edits(d, edits) -> None:
    """Apply (path, value, delete) edits to `d` in place; an edit whose path no longer
    exists (an earlier edit replaced a parent) is skipped."""
    for path, value, delete in edits:
        parent = d
        try:
            for k in path[:-1]:
                parent = parent[k]
            if delete and isinstance(parent, dict):
                parent.pop(path[-1], None)
            else:
                parent[path[-1]] = value
        except (KeyError, IndexError, TypeError):
            continue
