"""Behaviour trees in BT.CPP-style XML, through py_trees' own parser (`py_trees.parsers`).

The TCG behaviours are `PortsMixin` classes, so importing `tcg_bt.bt` registers
them under their class names: ``TCGSelector``, ``TCGGuard``, ``NaoAction``,
``SawyerAction``, ``SimHuman``, ``SimParticipant``, ``SimInspector``. What XML
cannot say (the model, the clock, a human object, an executor) is injected with
`functools.partial` by `registry`. A TCGSelector's children stand for the action
named by their ``action`` attribute, else by their own name::

    <root BTCPP_format="4" main_tree_to_execute="object_naming">
      <BehaviorTree ID="object_naming">
        <Parallel name="session" policy="success_on_one">
          <SimParticipant name="participant" script="incorrect, correct@overlap"/>
          <TCGSelector name="tcg">
            <NaoAction name="COMMAND"/> ...
          </TCGSelector>
        </Parallel>
      </BehaviorTree>
    </root>

Give every node a name: the parser makes up uuid names otherwise, and composites
default to memory="true".
"""
from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import Any

import py_trees
from py_trees.parsers.behaviour_tree_xml import XMLParserError, parse_behaviour_tree_xml
from py_trees.ports import get_ports_registry

from ..errors import InputError
from .actions import NaoAction, RobotAction, SawyerAction
from .humans import SimHuman, SimInspector, SimParticipant
from .selector import TCGGuard, TCGSelector


def registry(model, clock, human: Any = None, seed: int = 0, executor: Any = None,
             **selector_options: Any) -> dict[str, Any]:
    """The parser's tag -> constructor table, with the model, clock, human and executor bound."""
    robot = {"clock": clock, "model": model}
    if executor is not None:
        robot["executor"] = executor
    humans = {"clock": clock, "seed": seed}
    if human is not None:
        humans["human"] = human
    return {
        **get_ports_registry(),
        "TCGSelector": partial(TCGSelector, model=model, clock=clock, **selector_options),
        "TCGGuard": TCGGuard,
        "RobotAction": partial(RobotAction, **robot),
        "NaoAction": partial(NaoAction, **robot),
        "SawyerAction": partial(SawyerAction, **robot),
        "SimHuman": partial(SimHuman, **humans),
        "SimParticipant": partial(SimParticipant, **humans),
        "SimInspector": partial(SimInspector, **humans),
    }


def load_xml(path: str | Path, model, clock, human: Any = None, seed: int = 0,
             executor: Any = None, main_tree_id: str | None = None,
             **selector_options: Any) -> py_trees.behaviour.Behaviour:
    """Parse an XML tree file into a py_trees tree bound to `model` and `clock`.

    A tree that cannot be built (bad XML, an unknown tag, a TCGSelector whose
    subtrees do not match the model, a bad attribute) is an `InputError` naming the file.
    """
    try:
        return parse_behaviour_tree_xml(str(path), main_tree_id=main_tree_id,
                                        node_registry=registry(model, clock, human, seed, executor,
                                                               **selector_options))
    except (XMLParserError, ValueError, TypeError, KeyError) as exc:
        cause = exc.__cause__ if exc.__cause__ is not None else exc
        raise InputError(f"cannot build the tree: {cause}", str(path), field="TREE") from None
