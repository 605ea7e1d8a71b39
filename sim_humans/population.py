"""Populations of simulated people: who takes part in the sessions of a generated set.

``default`` is the population the shipped sets were made with: one fixed
participant / inspector / receiver and one operator for every session, and no draw
beyond the ones those sets always made (so the same seed gives byte-identical files).

``varied`` draws a personality per session, because people differ more than one
fixed distribution does, and a learner tried on few demonstrations meets exactly
those differences:

- timing spread: answers from right at the utterance's end (Allen `mi`) to late in
  the answer window; answers that begin during the utterance and end after it
  (`oi`), early or late in it; answers that end with it (`f`); short and long ones;
- response mixes: how often a person is right, wrong or silent, reaches early or
  late, waves an item off;
- who waits for whom: a third of the object-naming operators are impatient and act
  as soon as they have judged an answer, before it ended; operators react quickly or
  slowly and wait longer or shorter after silence; robots speak / move faster or
  slower;
- inspectors with a wide spread of inspection lengths and delays.

The protocols' rules are never varied (object naming: COMMAND, up to the maximum of
PROMPTs then ABORT, REWARD on CORRECT; packaging: the placement rule; handover: the
end-point rule and the k-th retraction), so every demonstration stays a correct
teacher's answer to what the person did.
"""
from __future__ import annotations

import random

POPULATIONS = ("default", "varied")


def check_population(population: str) -> str:
    if population not in POPULATIONS:
        raise ValueError(f"unknown population {population!r}, expected one of {POPULATIONS}")
    return population


def _speeds(rng: random.Random, labels, durations) -> dict[str, tuple[float, float]]:
    """One session's robot speed: every duration scaled by one factor, with twice the jitter."""
    speed = rng.uniform(0.8, 1.25)
    return {a: (round(durations[a][0] * speed, 3), 2 * durations[a][1]) for a in labels}


def _weights(rng: random.Random, names, floor: float = 0.05) -> dict[str, float]:
    return {n: floor + rng.random() for n in names}


def varied_session(task: str, rng: random.Random, max_prompts: int = 4) -> tuple[dict, dict]:
    """(OperatorConfig settings, human config settings) of one session of the varied population."""
    from tcg_bt.tasks import DEFAULT_DURATIONS, ROBOT_LABELS   # not .operator: it imports this module
    op: dict = {"durations": _speeds(rng, ROBOT_LABELS[task], DEFAULT_DURATIONS)}
    if task == "object_naming":
        op["react_gap"] = (rng.uniform(0.3, 1.2), 0.05)
        op["timeout_gap"] = (rng.uniform(0.15, 0.6), 0.03)
        if rng.random() < 1 / 3:
            op["judge"] = (0.25, rng.uniform(0.4, 0.9))
        timing = _weights(rng, ("after", "overlap", "during"))
        timing["after"] += 0.5
        human = dict(
            p_success=rng.uniform(0.25, 0.95), p_incorrect=rng.uniform(0.15, 0.85), timing=timing,
            correct_turn_weights=[0.2 + rng.random() for _ in range(max_prompts + 1)],
            after_delay=(0.0, rng.uniform(0.8, 2.8)),
            overlap_lead=(0.2, rng.uniform(0.8, 2.2)), overlap_tail=rng.uniform(0.1, 0.6),
            during_margin=rng.uniform(0.0, 0.3), during_finish=rng.uniform(0.0, 0.3),
            duration=(rng.uniform(0.3, 0.6), rng.uniform(0.9, 2.5)))
    elif task == "packaging":
        # the Sawyer's own pace between actions is not varied: a replay acts at the learned
        # pace, and inspections that end near a PICK end point would change their relation
        slow = rng.uniform(0.6, 1.8)   # a slow or quick inspector
        human = dict(delay=(0.05, rng.uniform(0.5, 3.0)),
                     detailed=(rng.uniform(1.0, 4.0) * slow, rng.uniform(8.0, 16.0) * slow),
                     superficial=(rng.uniform(0.5, 1.5) * slow, rng.uniform(3.0, 8.0) * slow))
    elif task == "handover":
        op["react_gap"] = (rng.uniform(0.3, 1.0), 0.05)
        op["timeout_gap"] = (rng.uniform(0.15, 0.6), 0.03)
        op["gap"] = (rng.uniform(0.15, 0.6), 0.03)
        human = dict(responses=_weights(rng, ("early", "late", "wave", "none")),
                     early_overlap=rng.uniform(0.2, 0.8), wave_during=rng.uniform(0.0, 0.6),
                     lead=(0.25, rng.uniform(0.6, 2.5)),
                     late_delay=(rng.uniform(0.1, 0.3), rng.uniform(0.8, 2.8)),
                     tail=rng.uniform(0.1, 0.6), margin=rng.uniform(0.0, 0.3),
                     duration=(rng.uniform(0.3, 0.6), rng.uniform(1.0, 2.5)))
        human["responses"]["none"] *= 0.6
    else:
        raise ValueError(f"no varied population for task {task!r}")
    return op, human
