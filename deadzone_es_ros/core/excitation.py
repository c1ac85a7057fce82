"""The external excitation r¹ of a closed-loop identification experiment (Appendix B, Fig B.1).

CL-MOESP needs an external signal r¹ that is persistently exciting and uncorrelated with the
noise; it is then used as the instrument (:mod:`.identification`). :class:`Excitation` is that
signal as a pure, deterministic function of the step index k (random access, seeded), so the
offline simulator and the controller node, which both call it once per step in the same order,
produce the same sequence bit for bit.

Kinds (parameter ``excitation.kind``):

* ``none`` — no excitation; :func:`build_excitation` returns None and nothing in the loop
  changes (no float operation is added to that path).
* ``prbs`` — a random binary signal ±a, each level held for ``excitation.clock_period``
  samples (seeded; a clock period of c samples puts most power below ~1/(2 c Ts) Hz).
* ``multisine`` — ``excitation.components`` sines with frequencies spread logarithmically over
  [``band_low``, ``band_high``] Hz and random phases (seeded), scaled so the RMS is a.

r¹(k) is zero outside [``start_time``, ``stop_time``) (a negative stop time = never stops).

Where r¹ enters the loop
------------------------
In Fig B.1 r¹ is added to the output of the stabilising controller K, so that the input of
the identified LTI system P is u = r¹ + K(r² − y). In this loop the actuator is D_δ and the
controller ends with the dead-zone inverse D̂_δ̂, whose whole purpose is D_δ ∘ D̂_δ̂ ≈ identity.
The excitation is therefore added to the LQG output v = −K x̂ *before* the dead-zone inverse,
u = D̂_δ̂(v + r¹): with a matched compensator the linear plant receives exactly v + r¹, the
Fig B.1 structure; added after D̂ the excitation would itself fall into the uncompensated
dead band (D_δ(D̂(v) + r¹) ≠ v + r¹) and lose its small values. Identification uses the
*measured* applied input u_a = D_δ(u) as the input of P, so the placement does not bias the
estimate; it only decides how much of r¹ reaches P. The Kalman filter is fed u or u_a as
before (``controller.kalman_input``), both of which contain r¹.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from .errors import ConfigError

#: values of ``excitation.kind``
KINDS = ("none", "prbs", "multisine")
_CHUNK = 4096


@dataclass(frozen=True)
class ExcitationConfig:
    kind: str
    amplitude: float
    clock_period: int
    band_low: float
    band_high: float
    components: int
    seed: int
    start_step: int
    stop_step: int          # -1 = never stops
    sample_time: float


def excitation_config(params: Mapping[str, Any]) -> ExcitationConfig:
    """The ``excitation.*`` parameters of a validated flat parameter map."""
    ts = float(params["sample_time"])
    start = float(params["excitation.start_time"])
    stop = float(params["excitation.stop_time"])
    low, high = float(params["excitation.band_low"]), float(params["excitation.band_high"])
    if params["excitation.kind"] == "multisine":
        if not low < high:
            raise ConfigError(f"parameter 'excitation.band_low': {low} Hz must be below band_high {high} Hz")
        if high > 0.5 / ts:
            raise ConfigError(f"parameter 'excitation.band_high': {high} Hz is above the Nyquist "
                              f"frequency {0.5 / ts:g} Hz")
    return ExcitationConfig(
        kind=params["excitation.kind"], amplitude=float(params["excitation.amplitude"]),
        clock_period=int(params["excitation.clock_period"]), band_low=low, band_high=high,
        components=int(params["excitation.components"]), seed=int(params["excitation.seed"]),
        start_step=max(0, int(round(start / ts))), stop_step=-1 if stop < 0 else int(round(stop / ts)),
        sample_time=ts)


class Excitation:
    """r¹(k) as a pure function of k: :meth:`value` (random access) and :meth:`sequence`."""

    def __init__(self, config: ExcitationConfig):
        if config.kind not in ("prbs", "multisine"):
            raise ValueError(f"excitation kind must be prbs or multisine, not {config.kind!r}")
        self.config = config
        self._chunk_index = -1
        self._chunk = np.zeros(0)
        if config.kind == "multisine":
            rng = np.random.default_rng([config.seed, 1])
            m = config.components
            self._freqs = (np.geomspace(config.band_low, config.band_high, m) if m > 1
                           else np.array([config.band_low]))
            self._phases = rng.uniform(0.0, 2 * math.pi, m)
            self._amp = config.amplitude * math.sqrt(2.0 / m)

    def _level(self, j: int) -> float:
        chunk = j // _CHUNK
        if chunk != self._chunk_index:
            rng = np.random.default_rng([self.config.seed, 0, chunk])
            self._chunk = np.where(rng.random(_CHUNK) < 0.5, -1.0, 1.0)
            self._chunk_index = chunk
        return float(self._chunk[j - chunk * _CHUNK])

    def active(self, k: int) -> bool:
        c = self.config
        return k >= c.start_step and (c.stop_step < 0 or k < c.stop_step)

    def value(self, k: int) -> float:
        """r¹(k)."""
        if not self.active(k):
            return 0.0
        c = self.config
        if c.kind == "prbs":
            return c.amplitude * self._level(k // c.clock_period)
        t = k * c.sample_time
        return float(self._amp * np.sin(2 * math.pi * self._freqs * t + self._phases).sum())

    def sequence(self, steps: int) -> np.ndarray:
        """r¹(0), …, r¹(steps − 1)."""
        return np.array([self.value(k) for k in range(steps)])


def build_excitation(params: Mapping[str, Any]) -> Excitation | None:
    """The excitation of a validated parameter map, or None for ``excitation.kind: none``."""
    if params.get("excitation.kind", "none") == "none":
        return None
    return Excitation(excitation_config(params))


__all__ = ["KINDS", "ExcitationConfig", "Excitation", "excitation_config", "build_excitation"]
