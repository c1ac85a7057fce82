"""A drifting true dead-zone: a seeded, reproducible schedule of steps and ramps of δ.

The thesis keeps the true dead-zone width δ of D_δ (eq 2.1) constant. A motor's dead-zone
changes while it runs (it warms up, wears, the load changes); a seeker left running all day
has to follow it. ``plant.dead_zone_schedule`` describes such a change as an offset Δδ(t)
added to ``true_dead_zone``: the plant applies D_δ(t) with δ(t) = max(true_dead_zone + Δδ(t), 0)
at sample t = k·Ts (k the plant's step index; the width never goes negative).

Syntax: items separated by ``;``, each a keyword and numbers separated by spaces::

    step T D                  at t = T s, Δδ jumps by D (D signed: +0.6 or -0.5)
    ramp T0 T1 R              from T0 to T1 s, Δδ changes at R per s (signed), then holds
    random T0 T1 N D SEED     N steps of ±D at times drawn uniformly in [T0, T1), signs drawn
                              too, from the seed SEED (numpy default_rng): the same string is
                              the same schedule on every machine

Items add up in the order written, e.g. ``"step 300 +0.6; ramp 400 700 0.005"``; ``""`` = no
schedule (the plant's arithmetic is then exactly the thesis's: no offset is added at all).
The offset is evaluated with the same float operations, in the same order, by the step
object (:class:`.plant.WheelPlant`) and the compiled kernels (a table of Δδ(k) passed in),
so lockstep and offline runs agree bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ConfigError

PARAMETER = "plant.dead_zone_schedule"

#: keyword -> (number of numbers, what they are) for the error messages
_ARITY = {"step": (2, "step T D"), "ramp": (3, "ramp T0 T1 R"), "random": (5, "random T0 T1 N D SEED")}


@dataclass(frozen=True)
class DeadZoneSchedule:
    """Parsed schedule: ``steps`` = ((T, D), …) in the order Δδ adds them, ``ramps`` = ((T0, T1, R), …)."""

    text: str
    steps: tuple[tuple[float, float], ...]
    ramps: tuple[tuple[float, float, float], ...]

    def offset(self, k: int, sample_time: float) -> float:
        """Δδ at sample k (t = k·Ts): the sum, in the schedule's order, of the steps with T ≤ t
        and of R·(min(max(t, T0), T1) − T0) for each ramp."""
        return float(self.offsets(np.array([k]), sample_time)[0])

    def offsets(self, ks: np.ndarray, sample_time: float) -> np.ndarray:
        """Δδ at each sample of ``ks`` (the same operations as :meth:`offset`)."""
        t = np.asarray(ks, dtype=np.int64) * sample_time
        out = np.zeros(t.shape)
        for time_s, size in self.steps:
            out = out + np.where(t >= time_s, size, 0.0)
        for begin, end, rate in self.ramps:
            out = out + rate * (np.minimum(np.maximum(t, begin), end) - begin)
        return out

    def width(self, base, k: int, sample_time: float):
        """δ(t) = max(base + Δδ(t), 0), base a float or an array of rows."""
        return np.maximum(np.asarray(base, dtype=float) + self.offset(k, sample_time), 0.0)


def _number(token: str, item: str) -> float:
    try:
        value = float(token)
    except ValueError:
        raise ConfigError(f"parameter '{PARAMETER}': {token!r} in {item!r} is not a number") from None
    if not np.isfinite(value):
        raise ConfigError(f"parameter '{PARAMETER}': {token!r} in {item!r} must be finite")
    return value


def parse_schedule(text: str) -> DeadZoneSchedule | None:
    """The schedule of ``text`` (None for an empty one); a ConfigError naming the parameter and
    the item at fault otherwise."""
    if not isinstance(text, str):
        raise ConfigError(f"parameter '{PARAMETER}': expected a string, got {text!r}")
    steps: list[tuple[float, float]] = []
    ramps: list[tuple[float, float, float]] = []
    for item in (part.strip() for part in text.split(";")):
        if not item:
            continue
        keyword, *tokens = item.split()
        keyword = keyword.lower()
        if keyword not in _ARITY:
            raise ConfigError(f"parameter '{PARAMETER}': unknown item {item!r}; write 'step T D', "
                              "'ramp T0 T1 R' or 'random T0 T1 N D SEED', separated by ';'")
        count, form = _ARITY[keyword]
        if len(tokens) != count:
            raise ConfigError(f"parameter '{PARAMETER}': {item!r} needs {count} numbers: '{form}'")
        values = [_number(token, item) for token in tokens]
        if keyword == "step":
            if values[0] < 0.0:
                raise ConfigError(f"parameter '{PARAMETER}': {item!r}: the time T must be >= 0")
            steps.append((values[0], values[1]))
        elif keyword == "ramp":
            begin, end, rate = values
            if not 0.0 <= begin < end:
                raise ConfigError(f"parameter '{PARAMETER}': {item!r}: need 0 <= T0 < T1")
            ramps.append((begin, end, rate))
        else:
            begin, end, n, size, seed = values
            if not 0.0 <= begin < end:
                raise ConfigError(f"parameter '{PARAMETER}': {item!r}: need 0 <= T0 < T1")
            if not (n.is_integer() and 1 <= n <= 10**5) or not (seed.is_integer() and 0 <= seed < 2**32):
                raise ConfigError(f"parameter '{PARAMETER}': {item!r}: N must be an integer in [1, 100000] "
                                  "and SEED an integer in [0, 2^32)")
            rng = np.random.default_rng(int(seed))
            times = np.sort(rng.uniform(begin, end, int(n)))
            signs = rng.choice((-1.0, 1.0), int(n))
            steps.extend((float(t), float(s * size)) for t, s in zip(times, signs))
    if not steps and not ramps:
        return None
    return DeadZoneSchedule(text, tuple(steps), tuple(ramps))


__all__ = ["PARAMETER", "DeadZoneSchedule", "parse_schedule"]
