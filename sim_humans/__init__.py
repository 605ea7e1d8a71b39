"""Simulated humans and a simulated teleoperator for the paper's two tasks and a third one.

They replace the user studies: the operator generates timed demonstrations in
simulated time, the humans answer robot actions closed-loop (also for behaviour-tree
leaves and replay), and `NoisyPerception` degrades what the robot perceives. Tasks:
object naming (NAO), packaging (Sawyer) and `handover` (a robot arm hands an item
over; see `sim_humans.receiver`). Populations (`sim_humans.population`): the fixed
``default`` one of the shipped sets, and ``varied`` with a personality per session.
"""
from .inspector import Inspector, InspectorConfig
from .leaves import HUMANS, SimInspector, SimParticipant, human_for
from .noise import (KINDS, PROFILES, Detection, NoiseProfile, NoisyPerception, PerceptionNoise,
                    corrupt_demonstration, profile)
from .operator import (DEFAULT_DURATIONS, HANDOVER_ROBOT, PLACEMENTS, ROBOT_LABELS, TASK_SPECS,
                       TASKS, TRANSITIONS, OperatorConfig, TaskSpec, default_human, demonstrate,
                       generate, generate_heldout, handover_rule, object_naming_patterns, pattern,
                       placement_for, task_of, write_set)
from .participant import Participant, ParticipantConfig, parse_script
from .population import POPULATIONS, varied_session
from .receiver import Receiver, ReceiverConfig

__all__ = [
    "DEFAULT_DURATIONS", "HANDOVER_ROBOT", "HUMANS", "PLACEMENTS", "POPULATIONS", "ROBOT_LABELS",
    "SimInspector", "SimParticipant", "human_for",
    "TASK_SPECS", "TASKS", "TRANSITIONS", "Inspector", "InspectorConfig", "NoisyPerception",
    "OperatorConfig", "Participant", "ParticipantConfig", "Receiver", "ReceiverConfig", "TaskSpec",
    "default_human", "demonstrate", "generate", "generate_heldout", "handover_rule",
    "object_naming_patterns", "parse_script", "pattern", "placement_for", "task_of",
    "varied_session", "write_set",
    "Detection", "KINDS", "NoiseProfile", "PROFILES", "PerceptionNoise", "corrupt_demonstration",
    "profile",
]
