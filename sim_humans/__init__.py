"""Simulated humans and a simulated teleoperator for the paper's two tasks.

They replace the user studies: the operator generates timed demonstrations in
simulated time, the humans answer robot actions closed-loop (also for behaviour-tree
leaves and replay), and `NoisyPerception` degrades what the robot perceives.
"""
from .inspector import Inspector, InspectorConfig
from .noise import NoisyPerception
from .operator import (DEFAULT_DURATIONS, PLACEMENTS, ROBOT_LABELS, TASKS, TRANSITIONS,
                       OperatorConfig, default_human, demonstrate, generate, generate_heldout,
                       object_naming_patterns, pattern, placement_for, write_set)
from .participant import Participant, ParticipantConfig, parse_script

__all__ = [
    "DEFAULT_DURATIONS", "PLACEMENTS", "ROBOT_LABELS", "TASKS", "TRANSITIONS",
    "Inspector", "InspectorConfig", "NoisyPerception", "OperatorConfig", "Participant",
    "ParticipantConfig", "default_human", "demonstrate", "generate", "generate_heldout",
    "object_naming_patterns", "parse_script", "pattern", "placement_for", "write_set",
]
