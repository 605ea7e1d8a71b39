"""The TCG inside py_trees: the selector, the guard, robot and simulated-human leaves, trees.

    import tcg_bt, tcg_bt.bt as bt
    clock = tcg_bt.SimClock()
    tcg = bt.TCGSelector("tcg", model, {"COMMAND": my_command_subtree, ...}, clock)

Importing this package registers the behaviours with py_trees' XML parser
(see `tcg_bt.bt.xml_trees`).
"""
from .actions import (NAO_ACTIONS, SAWYER_MOTIONS, Command, Executor, NaoAction, RobotAction,
                      RobotExecutor, SawyerAction, SimExecutor)
from .humans import (ReplayHuman, Silent, SimHuman, SimInspector, SimParticipant, inspector,
                     participant, recorded_durations)
from .run import RunResult, default_model, load_tree, replay_tree, run
from .selector import (ACTION, OBSERVATIONS, ActionInfo, ActionRecord, TCGGuard, TCGSelector,
                       status_line)
from .xml_trees import load_xml, registry

__all__ = ["ACTION", "NAO_ACTIONS", "OBSERVATIONS", "SAWYER_MOTIONS", "ActionInfo", "ActionRecord",
           "Command", "Executor", "NaoAction", "ReplayHuman", "RobotAction", "RobotExecutor",
           "RunResult", "SawyerAction", "Silent", "SimExecutor", "SimHuman", "SimInspector",
           "SimParticipant", "TCGGuard", "TCGSelector", "default_model", "inspector", "load_tree",
           "load_xml", "participant", "recorded_durations", "registry", "replay_tree", "run",
           "status_line"]
