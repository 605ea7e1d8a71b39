"""The collaborative packaging task (Sawyer): the TCG chooses PICK and where to place the item."""
from tcg_bt.bt.actions import SawyerAction
from tcg_bt.bt.humans import SimHuman
from tcg_bt.bt.selector import TCGSelector
from tcg_bt.tasks import PACKAGING
from tcg_bt.bt.trees._common import session

TASK = "packaging"
ACTIONS = PACKAGING.actions   # PICK, P_DQA, P_SQA, P_BOX


def robot(model, clock, executor=None, name="tcg", **options):
    """The robot's tree: one Sawyer motion leaf per action under the TCG."""
    actions = {a: SawyerAction(a, clock=clock, executor=executor, model=model) for a in ACTIONS}
    return TCGSelector(name, model, actions, clock, **options)


def build(model, clock, human=None, seed=0, executor=None, **options):
    tcg = robot(model, clock, executor, **options)
    if human is None:
        return tcg
    return session("packaging", SimHuman("inspector", human=human, clock=clock, seed=seed), tcg)
