"""The perception model: what real responses look like in training, and a run-time filter.

Speech recognisers and vision detectors do not report a human action as one clean
interval: they split it into pieces, add short fragments that were never there,
and report late. Short spurious detections are the main avoidable loss of the
TCG under noise (a fragment during a PICK reads as an inspection and changes the
placement; a fragment during a PROMPT reads as an answer). Learning therefore
also stores, per transition label, how perception looked in the demonstrations
(`learn_perception`):

- the distribution of response durations (quantiles) and a *margin*: how far
  below the shortest training duration a real response may still fall (the
  largest of twice the tolerance, three times the mean spacing of the five
  shortest durations, range/(n+1), the expected distance from the sample
  minimum to the true lower bound of a uniform spread, and the spread of the
  people: a new person may be quicker than any seen, so the gate is at most the
  shortest divided by exp(1.75 sd of the log-durations)); a label seen fewer than 20
  times is not gated at all (a new response falls below the shortest of n with
  probability 1/(n+1));
- the shortest gap between two distinct responses (same label, else any label);
- where the responses to each robot action began (`LabelPerception.onsets`: the earliest and
  latest onset since the action began, and how many; the action answered is the latest
  one begun at or before the response);
- learned through perception (`tcg-bt learn --perceived`: the demonstrations were
  recorded through the robot's own recogniser, `tcg_bt.learning.through_perception`):
  a *floor* per label, below which a detection was a fragment. Each detection that
  triggered (or, once the fragments before it are dropped, would trigger) a decision is
  judged against the TCG counted so far: *ignored* when the teacher's next action is
  likelier by `DECISIVE` after the alternative (the detection before it, or a timeout),
  *acted on* when likelier after it; where neither, by the teacher's timing (the next
  action came as late after it as after silence: ignored; sooner: acted on). The floor keeps the fewest ignored detections plus
  `REAL_COST` times the acted-on ones it drops (`fragment_floor`), or lies in the
  emptiest valley of the durations below which the ignored are at least half the
  acted-on (fragments where the real response was missed look acted on); clean
  recordings (`--perception-from`) weigh `CLEAN_WEIGHT` acted-on responses each, pooled
  across labels for a label with fewer than 20. Detections begun during the robot
  action and after it get floors of their own where their evidence shows one
  (`LabelPerception.onset_floors`, `required(confidence, during)`).

At run time `PerceptionFilter` (inside `PolicySelector`, on by default when the
model has these statistics):

- merges same-label pieces separated by less than half the learned gap, and never
  by more than `max_dropout` (0.5 s by default: a detector's dropout of a few frames,
  a recogniser's pause inside an utterance), into one response; a merge only ever
  extends a response. The task bounds the merge (it must never join two distinct
  responses), perception bounds it too: a wider merge would join a spurious
  fragment that follows a real response and move the real response's end;
- counts a detection as a response only once it has lasted the *gate*, the
  learned minimum less the margin (a confidence c, where perception gives one,
  moves the gate: minimum - 2·c·margin, so c = 0.5 is the plain gate, never
  below three quarters of the gate); a finished
  detection shorter than that is dropped and counted as ``spurious`` once no
  continuation can merge with it any more;
- judges a detection by its onset against the robot action too, where the model learned
  it (`LabelPerception.onset_floors`, learned through perception): one begun while the
  latest robot action was going on must last that onset's floor, one begun after the
  action ended the other's (the selector tells the filter when the action began,
  `barrier`, and ended, `action_end`); a detection begun before the latest action began
  has the plain gate. `explain` says which onset judged a dropped detection;
- judges where a detection begins against where the responses to the latest robot action
  began in training, whatever their label (`PerceptionModel.window`: the earliest and
  latest onset, widened by the detection's label margin; an action answered fewer than
  `MIN_GATED` times has none): one begun before the window, or later in the action than
  it while the action goes on, counts only once it has lasted the label's lower quartile
  (`LabelPerception.out_of_place`). A fragment falls anywhere in and after the action, a
  real response where they began; after the action ended any onset is in place (people
  answer after very different delays), and a merged response is in place when one of its
  pieces is;
- holds a decision that falls due while a detection that would change it is still
  too young to judge, until it is old enough or for at most the label's margin;
- tells pieces apart by their observation identity (`Observation.id`), so a
  fragment that begins near a real onset is a piece of its own and never closes
  (shortens) the real response;
- calls a finished response *weak* when it is shorter than its label's lower
  quartile in training (fewer than 20 seen: than the shortest; `PerceptionFilter.weak`)
  and perception doubted it, or it answers a robot action answered one response at a
  time in training (`PerceptionModel.one_at_a_time`: counted per action, `turns`; no
  action of the task ever answered twice). Most fragments that pass the gate are weak
  and few real responses are, so the selector sets a weak response aside for any
  response that is not weak (a fragment after the real answer: the answer decides),
  and lets a doubted weak trigger keep the node listening for its whole window (a
  fragment during a PROMPT followed by the real answer). A weak response alone still
  counts (a doubted one only later); the noise-free sessions of the experiments make
  the same decisions.
"""
from .counts import (CLEAN_WEIGHT, GAP, MIN_IGNORED, REAL_COST, PerceptionCounts, bin_edge,
                     calibrate, clean_evidence, fragment_floor, learn_perception)
from .learned import (CONFIDENT, DOUBTFUL, LOW, MAX_DROPOUT, MERGE_FRACTION, MIN_GATED, PACE,
                      QUANTILES, SPREAD, LabelPerception, PerceptionModel)
from .run_filter import PerceptionFilter, Response, filter_spans

__all__ = [
    "CLEAN_WEIGHT", "CONFIDENT", "DOUBTFUL", "GAP", "LOW", "LabelPerception", "MAX_DROPOUT",
    "MERGE_FRACTION", "MIN_GATED", "MIN_IGNORED", "PACE", "PerceptionCounts",
    "PerceptionFilter", "PerceptionModel", "QUANTILES", "REAL_COST", "Response", "SPREAD",
    "bin_edge", "calibrate", "clean_evidence", "filter_spans", "fragment_floor",
    "learn_perception"]
