"""Noisy perception between the simulated human and the model.

The paper's two failed validation sessions came from the speech recogniser; this
stage reproduces such failures on purpose, scaled by one `rate`, so a model's
robustness can be measured: missed and spurious responses, label confusions and
onset/offset jitter. At rate 0 it is the identity.
"""
from __future__ import annotations

import random
from typing import Sequence

from tcg_bt.demonstrations import Action, reindex


class NoisyPerception:
    """Corrupts observed human actions; deterministic for a seed (and call sequence)."""

    def __init__(self, rate: float, seed: int | random.Random | None = 0,
                 labels: Sequence[str] = ("CORRECT", "INCORRECT"),
                 spurious_duration: tuple[float, float] = (0.2, 0.6), spurious_spread: float = 1.0,
                 jitter_sd: float = 1.0):
        if not 0.0 <= rate <= 1.0:
            raise ValueError(f"rate must be in [0, 1], got {rate}")
        if not labels:
            raise ValueError("labels must not be empty")
        self.rate = rate
        self.rng = seed if isinstance(seed, random.Random) else random.Random(seed)
        self.labels = tuple(labels)
        self.spurious_duration = spurious_duration
        self.spurious_spread = spurious_spread  # spurious onsets fall up to this long after the action
        self.jitter_sd = jitter_sd              # sd per unit rate, seconds

    def apply(self, observations: Sequence[Action], robot_actions: Sequence[Action] | None = None
              ) -> list[Action]:
        """The observations as perceived: sorted by start, `index` renumbered per label."""
        if self.rate == 0:
            return list(observations)
        rng, rate = self.rng, self.rate
        out = []
        for a in observations:
            if rng.random() < rate:
                continue  # missed
            label = a.label
            others = [x for x in self.labels if x != label]
            if others and rng.random() < rate:
                label = rng.choice(others)  # confused
            sd = rate * self.jitter_sd
            s = max(0.0, a.start + rng.gauss(0.0, sd))
            e = max(s, a.end + rng.gauss(0.0, sd))
            out.append(Action(label, round(s, 3), round(e, 3), True))
        for r in robot_actions or ():
            if rng.random() < rate:
                s = rng.uniform(r.start, r.end + self.spurious_spread)
                e = s + rng.uniform(*self.spurious_duration)
                out.append(Action(rng.choice(self.labels), round(s, 3), round(e, 3), True))
        return reindex(out)
