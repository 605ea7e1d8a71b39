"""The model as data: `TCGModel` and its parts (`graph`), the model file (`model_file`: load,
save, to and from plain data) and its one validator (`schema`; a kept
statistics block: `statistics_schema`).

    model = tcg_bt.model.load("tcg_bt/models/object_naming.yaml")
    print(model.describe())
"""
from .graph import (Edge, Group, Node, Table, TCGModel, allowed_destinations, listens_for, mates,
                    never_timed_out, to_dict, unheard)
from .model_file import checked_dumps, dumps, from_dict, load, loads, save
from .schema import FORMAT

__all__ = ["FORMAT", "Edge", "Group", "Node", "TCGModel", "Table", "allowed_destinations",
           "checked_dumps", "dumps", "from_dict", "listens_for", "load", "loads", "mates",
           "never_timed_out", "save", "to_dict", "unheard"]
