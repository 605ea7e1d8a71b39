"""The object-naming intervention (NAO): the TCG chooses COMMAND, PROMPT, REWARD or ABORT.

Absolute imports, so the file also runs as `tcg-bt run path/to/object_naming.py`.
"""
from tcg_bt.bt.actions import NaoAction
from tcg_bt.bt.humans import SimHuman
from tcg_bt.bt.selector import TCGSelector
from tcg_bt.tasks import OBJECT_NAMING
from tcg_bt.bt.trees._common import session

TASK = "object_naming"
ACTIONS = OBJECT_NAMING.actions   # COMMAND, PROMPT, REWARD, ABORT


def robot(model, clock, executor=None, name="tcg", **options):
    """The robot's tree: one NAO leaf per action under the TCG."""
    actions = {a: NaoAction(a, clock=clock, executor=executor, model=model) for a in ACTIONS}
    return TCGSelector(name, model, actions, clock, **options)


def build(model, clock, human=None, seed=0, executor=None, **options):
    tcg = robot(model, clock, executor, **options)
    if human is None:
        return tcg
    return session("object_naming", SimHuman("participant", human=human, clock=clock,
                                                   seed=seed), tcg)
