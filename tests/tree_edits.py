"""Edits of nested plain data (a model or statistics block as loaded from YAML), shared by
the property tests that set fields of real files to any value."""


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
