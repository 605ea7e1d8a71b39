"""Behaviour trees in BT.CPP-style XML, through py_trees' own parser (`py_trees.parsers`).

The TCG behaviours are `PortsMixin` classes, so importing `tcg_bt.bt` registers
them under their class names: ``TCGSelector``, ``TCGGuard``, ``RobotAction``,
``NaoAction``, ``SawyerAction``, ``SimHuman`` (importing `sim_humans` adds
``SimParticipant`` and ``SimInspector``). What XML cannot say (the model, the clock, a
human object, an executor) is injected with `functools.partial` by `registry`.

Your own leaves: ``register_behaviour("MyLeaf", MyLeaf)`` makes ``<MyLeaf name=".."
speed="0.5"/>`` build ``MyLeaf(name=.., speed=0.5)`` (attributes converted by the
constructor's type hints; a plain py_trees behaviour is accepted). The tree's
infrastructure reaches the leaf at setup: `tcg_bt.bt.setup_tree` (and `run`,
`tcg_bt.testing`) call ``setup(clock=..., model=..., executor=...)`` on every node, as
py_trees_ros hands a node to its behaviours. A TCGSelector's children stand for the action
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

XML trees are the format for trees from untrusted sources: `check_xml` runs
before py_trees' parser and refuses, without building anything, a file that is
not a regular file, an `<Include>` of a missing file, a `<SubTree>` that refers
to itself, and trees deeper than `MAX_TREE_DEPTH` or larger than
`MAX_TREE_NODES` once subtrees are expanded (3 KB of nested SubTrees can stand
for 2^22 behaviours). A `.py` tree is code and runs with the user's rights: it
must be trusted; `call_tree_code` only turns what it raises (an exception, a
recursion, `sys.exit`) into an `InputError` with its message.
"""
from __future__ import annotations

import functools
import os
import re
import xml.etree.ElementTree as ET
from functools import partial
from pathlib import Path
from typing import Any, Callable

import py_trees
from py_trees.parsers.behaviour_tree_xml import XMLParserError, parse_behaviour_tree_xml
from py_trees.ports import PortsMixin, get_ports_registry

from ..clock import Clock
from ..errors import InputError
from ..files import check_regular, read_bytes
from ..limits import token
from ..model import TCGModel
from ..protocols import Executor, Human
from .actions import NaoAction, RobotAction, SawyerAction
from .humans import SimHuman
from .guard import TCGGuard
from .selector import TCGSelector

INFRASTRUCTURE = ("model", "clock", "human", "seed", "executor")
INJECTED = ("model", "clock", "human", "executor")      # objects: never an XML attribute
_USER: dict[str, tuple[type, tuple[str, ...]]] = {}


def register_behaviour(tag: str, cls: type, bind: tuple[str, ...] | list[str] = ()) -> type:
    """Make `cls` usable as ``<tag/>`` in XML trees; returns the class the parser builds.

    `bind` names constructor arguments the loader passes from its own (any of model,
    clock, human, seed, executor; a human is passed only when one is given). Everything
    else a leaf needs arrives at ``setup(**kwargs)``. A plain py_trees behaviour (not a
    `PortsMixin`) is wrapped in a subclass with no ports.
    """
    if not (isinstance(cls, type) and issubclass(cls, py_trees.behaviour.Behaviour)):
        raise TypeError(f"register_behaviour({tag!r}): {cls!r} is not a py_trees behaviour class")
    unknown = set(bind) - set(INFRASTRUCTURE)
    if unknown:
        raise ValueError(f"register_behaviour({tag!r}): cannot bind {sorted(unknown)}; "
                         f"choose from {', '.join(INFRASTRUCTURE)}")
    if not issubclass(cls, PortsMixin):
        cls = _with_ports(cls)
    _USER[tag] = (cls, tuple(bind))
    return cls


def _with_ports(cls: type) -> type:
    """`cls` as a PortsMixin with no ports; its constructor's type hints still convert attributes."""
    def __init__(self, *args: Any, behaviour_class_name: str | None = None, **kwargs: Any) -> None:
        PortsMixin.__init__(self, *args, behaviour_class_name=behaviour_class_name, **kwargs)
    functools.update_wrapper(__init__, cls.__init__)
    return type(cls.__name__, (PortsMixin, cls), {"INPUT_PORTS": {}, "OUTPUT_PORTS": {},
                                                  "__init__": __init__, "__module__": cls.__module__,
                                                  "__doc__": cls.__doc__}, register=False)


def registry(model: TCGModel, clock: Clock, human: Human | None = None, seed: int = 0,
             executor: Executor | None = None,
             **selector_options: Any) -> dict[str, Any]:
    """The parser's tag -> constructor table, with the model, clock, human and executor bound."""
    robot = {"clock": clock, "model": model}
    if executor is not None:
        robot["executor"] = executor
    humans = {"clock": clock, "seed": seed}
    if human is not None:
        humans["human"] = human
    given = {"model": model, "clock": clock, "human": human, "seed": seed, "executor": executor}
    user = {tag: partial(cls, **{k: given[k] for k in bind if given[k] is not None}) if bind else cls
            for tag, (cls, bind) in _USER.items()}
    return {
        **get_ports_registry(),
        **user,
        "TCGSelector": partial(TCGSelector, model=model, clock=clock, **selector_options),
        "TCGGuard": partial(TCGGuard, clock=clock),
        "RobotAction": partial(RobotAction, **robot),
        "NaoAction": partial(NaoAction, **robot),
        "SawyerAction": partial(SawyerAction, **robot),
        "SimHuman": partial(SimHuman, **humans),
    }


def load_xml(path: str | Path, model: TCGModel, clock: Clock, human: Human | None = None,
             seed: int = 0, executor: Executor | None = None, main_tree_id: str | None = None,
             **selector_options: Any) -> py_trees.behaviour.Behaviour:
    """Parse an XML tree file into a py_trees tree bound to `model` and `clock`.

    A tree that cannot be built (bad XML, an unknown tag, a TCGSelector whose
    subtrees do not match the model, a bad attribute) is an `InputError` naming the file.
    """
    check_xml(path)
    try:
        return parse_behaviour_tree_xml(str(path), main_tree_id=main_tree_id,
                                        node_registry=registry(model, clock, human, seed, executor,
                                                               **selector_options),
                                        logger=_StrictAttributes())
    except (XMLParserError, ValueError, TypeError, KeyError, AssertionError, RuntimeError) as exc:
        # AssertionError: py_trees' check of a <BehaviorTree> with no or two roots;
        # RuntimeError: a cycle of {key} remappings; NotImplementedError is a RuntimeError
        cause = exc.__cause__ if exc.__cause__ is not None else exc
        raise InputError(f"cannot build the tree: {cause}", str(path), field="TREE") from None


class _StrictAttributes:
    """The parser's logger: an attribute it cannot convert to its constructor's type hint
    (`<OneShot policy="whenever">`, `<Retry num_failures="x">`, `min_confidence="high"`) is
    an error, where py_trees warns and passes the string on (to fail in a tick, or never)."""

    def debug(self, msg: str) -> None:
        pass

    info = debug
    error = debug

    def warning(self, msg: str) -> None:
        found = _NOT_CONVERTED.match(msg)
        if found:
            kind = found["type"]
            kind = kind[len("<class '"):-2] if kind.startswith("<class '") else \
                kind[len("<enum '"):-2] if kind.startswith("<enum '") else kind
            raise ValueError(f"attribute {found['key']}={token(found['value'])} is not "
                             f"{'an' if kind[:1].lower() in 'aeiou' else 'a'} {kind}")


_NOT_CONVERTED = re.compile(r"Failed to convert '(?P<key>[^:]*): (?P<value>.*)' to type '(?P<type>.*?)'"
                            r"(?:\. Result: |: )", re.S)


# --- limits on XML trees, errors of Python trees --------------------------------------------
MAX_TREE_NODES = 10_000       # behaviours once every SubTree is expanded
MAX_TREE_DEPTH = 100          # nesting, SubTrees expanded (py_trees builds trees recursively)
MAX_INCLUDES = 100            # files pulled in by <Include>/<Import>
MAX_HZ = 1000.0               # `tcg-bt run --hz`
MAX_TICKS = 2_000_000         # `tcg-bt run`: --hz x --max-time (a run that never ends is cut)
MAX_SIM_SECONDS = 86_400.0    # `tcg-bt run --max-time`: a simulated day


def _parse(path: str) -> ET.Element:
    try:
        root = ET.fromstring(read_bytes(path, "tree"))
    except ET.ParseError as exc:
        raise InputError(f"not well-formed XML: {exc}", path, field="TREE") from None
    except LookupError as exc:      # encoding="klingon" in the XML declaration
        raise InputError(f"not well-formed XML: {exc}", path, field="TREE") from None
    for elem in root.iter():
        given = [a for a in INJECTED if a in elem.attrib]
        if given:
            raise InputError(f"attribute {given[0]!r} of <{elem.tag}> (name "
                             f"{token(elem.attrib.get('name', ''))}): the loader gives the "
                             f"{', '.join(INJECTED)}, a tree file cannot", path, field="TREE")
    return root


def check_xml(path: str | Path) -> None:
    """Refuse an XML tree beyond the limits above (see the module docstring) before it is built."""
    top = str(path)
    trees, main = _tree_elements(top)
    measured = _TreeSizes(trees, top)
    for tree_id in ([main] if main in trees else list(trees)):
        n, d = measured.size(tree_id)
        if n > MAX_TREE_NODES:
            raise InputError(f"the tree has more than {MAX_TREE_NODES} nodes once its SubTrees are "
                             "expanded", top, field="TREE")
        if d > MAX_TREE_DEPTH:
            raise InputError(f"the tree is nested more than {MAX_TREE_DEPTH} levels deep", top,
                             field="TREE")


def _tree_elements(top: str) -> tuple[dict[str, ET.Element], str | None]:
    """The BehaviorTrees of the file and its top-level includes, as py_trees reads them (ID ->
    element, the first of an ID kept), and the main tree's ID."""
    trees: dict[str, ET.Element] = {}
    pending, seen_files = [os.path.abspath(top)], set()
    main = None
    while pending:
        current = pending.pop()
        if current in seen_files:
            continue
        seen_files.add(current)
        if len(seen_files) > MAX_INCLUDES:
            raise InputError(f"more than {MAX_INCLUDES} included files", top, field="TREE")
        root = _parse(current if current != os.path.abspath(top) else top)
        if main is None:
            main = root.attrib.get("main_tree_to_execute")
        for child in root:
            if not isinstance(child.tag, str):
                continue
            if child.tag.lower() in ("include", "import"):
                pending.append(_included(child, current, top))
            elif child.tag == "BehaviorTree" and "ID" in child.attrib:
                trees.setdefault(child.attrib["ID"], child)
    return trees, main


def _included(child: ET.Element, current: str, top: str) -> str:
    """The absolute path of the file an <include> (or <import>) of `current` names, checked."""
    src = child.attrib.get("src") or child.attrib.get("file")
    if not src:
        raise InputError(f"<{child.tag}> needs a file= attribute", current, field="TREE")
    target = src if os.path.isabs(src) else os.path.join(os.path.dirname(current), src)
    if not os.path.exists(target):
        shown = top if current == os.path.abspath(top) else current
        raise InputError(f"<{child.tag}> of a missing file {token(src)}", shown, field="TREE")
    check_regular(target, "tree")
    return os.path.abspath(target)


class _TreeSizes:
    """The expanded size and depth of each BehaviorTree, memoised, SubTree cycles refused."""

    def __init__(self, trees: dict[str, ET.Element], top: str) -> None:
        self.trees, self.top = trees, top
        self.known: dict[str, tuple[int, int]] = {}
        self.active: set[str] = set()

    def size(self, tree_id: str) -> tuple[int, int]:
        """(nodes, depth) of the tree once its SubTrees are expanded; the walk stops once
        either is beyond its limit."""
        if tree_id in self.known:
            return self.known[tree_id]
        if tree_id in self.active:
            raise InputError(f"SubTree {token(tree_id)} includes itself", self.top, field="TREE")
        if len(self.active) >= MAX_TREE_DEPTH:
            return 0, MAX_TREE_DEPTH + 1
        self.active.add(tree_id)
        total, deepest = 0, 0
        stack = [(child, 1) for child in self.trees[tree_id]]
        while stack and total <= MAX_TREE_NODES and deepest <= MAX_TREE_DEPTH:
            elem, depth = stack.pop()
            if elem.tag in ("SubTree", "SubTreePlus") and elem.attrib.get("ID") in self.trees:
                n, d = self.size(elem.attrib["ID"])       # a SubTree counts as one level
                total, deepest = total + n, max(deepest, depth + d)
            else:
                total, deepest = total + 1, max(deepest, depth)
                stack.extend((c, depth + 1) for c in elem)
        self.active.discard(tree_id)
        self.known[tree_id] = (total, deepest)
        return self.known[tree_id]


def call_tree_code(path: str | Path, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """Run code from a .py tree file (its import or its build()); whatever it raises or exits
    with becomes an `InputError` with its message (the command exits 2, no traceback)."""
    try:
        return fn(*args, **kwargs)
    except (InputError, KeyboardInterrupt):
        raise
    except RecursionError:
        raise InputError("the tree code recursed without end (RecursionError)", str(path),
                         field="TREE") from None
    except SystemExit as exc:
        raise InputError(f"the tree code called sys.exit({exc.code!r})", str(path), field="TREE") from None
    except BaseException as exc:       # noqa: BLE001 - any error of untrusted-shape code
        raise InputError(f"the tree code raised {type(exc).__name__}: {exc}", str(path),
                         field="TREE") from None
