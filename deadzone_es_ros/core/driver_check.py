"""What ``deadzone-es check-driver`` measures of a running plant driver, row by row (ROS-free).

The driver contract (docs/robot.md): a node publishes /measurement (sensor_msgs/JointState:
``name`` = the design model's output names + ``u_applied``, ``position`` = y(k) + [applied
input], all finite, stamped with the system clock at the sample), /theta (θ(k)) at 1/Ts, and
subscribes /u; the applied input of step k is the u that answered measurement k−1 (the
predictive LQG, eq 4.13: u(k) from x̂(k|k−1)); when u stops for its watchdog timeout the
driver turns the motor off (u_applied = 0) and goes on publishing.

Each ``check_*`` function takes what the verb recorded and returns a :class:`Row`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: The rate row passes within this fraction of 1/Ts; the jitter row when the median period
#: deviation is below this fraction of Ts; the stamp row when the median age at receipt is below this [s].
RATE_TOLERANCE = 0.2
JITTER_FRACTION = 0.5
STAMP_AGE_LIMIT_S = 0.5
#: The step row: the best lag must be this (periods) and the correlation of the steps at least this.
EXPECTED_LAG = 0
MIN_CORRELATION = 0.5
MAX_LAG = 4


@dataclass(frozen=True)
class Row:
    name: str
    passed: bool | None          # None: not run (a row before it failed)
    measured: str
    expected: str

    @property
    def verdict(self) -> str:
        return "not run" if self.passed is None else ("PASS" if self.passed else "FAIL")


def not_run(name: str, expected: str, why: str) -> Row:
    return Row(name, None, why, expected)


def check_layout(names: list[tuple[str, ...]], positions: list[tuple[float, ...]],
                 output_names: tuple[str, ...]) -> Row:
    """/measurement: name = output_names + [u_applied] in every message, that many positions, all finite."""
    want = tuple(output_names) + ("u_applied",)
    expected = f"{len(want)} positions [{', '.join(want)}], finite"
    if not names:
        return Row("measurement layout", False, "no /measurement received", expected)
    bad_names = [n for n in names if tuple(n) != want]
    bad_count = [p for p in positions if len(p) != len(want)]
    nonfinite = sum(1 for p in positions if not all(math.isfinite(v) for v in p))
    if bad_names or bad_count:
        sample_n, sample_p = (bad_names or [names[0]])[0], (bad_count or [positions[0]])[0]
        return Row("measurement layout", False, f"{len(sample_p)} positions [{', '.join(sample_n)}] "
                   f"in {max(len(bad_names), len(bad_count))} of {len(names)} messages", expected)
    if nonfinite:
        return Row("measurement layout", False, f"{nonfinite} of {len(positions)} messages with a non-finite value",
                   expected)
    return Row("measurement layout", True, f"{len(want)} positions [{', '.join(want)}] in all {len(names)}, finite",
               expected)


def check_theta(thetas: list[float], measurements: int) -> Row:
    expected = "one finite θ per measurement"
    if not thetas:
        return Row("theta", False, "no /theta received", expected)
    finite = [abs(v) for v in thetas if math.isfinite(v)]
    nonfinite = len(thetas) - len(finite)
    ratio = len(thetas) / max(1, measurements)
    ok = nonfinite == 0 and abs(ratio - 1.0) <= RATE_TOLERANCE
    peak = f", |θ| up to {max(finite):.3g} rad" if finite else ""
    return Row("theta", ok, f"{len(thetas)} for {measurements} measurements, {nonfinite} non-finite{peak}", expected)


def check_rate(arrivals_s: list[float], sample_time: float) -> Row:
    """Mean rate (count over span) of /measurement as received, against 1/Ts."""
    target = 1.0 / sample_time
    expected = f"{target:g} Hz ± {RATE_TOLERANCE:.0%}"
    if len(arrivals_s) < 2 or arrivals_s[-1] <= arrivals_s[0]:
        return Row("rate", False, f"{len(arrivals_s)} messages: no rate", expected)
    rate = (len(arrivals_s) - 1) / (arrivals_s[-1] - arrivals_s[0])
    return Row("rate", abs(rate / target - 1.0) <= RATE_TOLERANCE, f"{rate:.1f} Hz", expected)


def _deviations_ms(times_s) -> np.ndarray:
    periods = np.diff(np.asarray(times_s, dtype=float))
    return np.abs(periods - periods.mean()) * 1e3


def check_jitter(arrivals_s: list[float], stamps_s: list[float], sample_time: float) -> Row:
    """Period jitter |Δt − T̄| against the mean period T̄ (the rate row judges T̄ against Ts): of the
    stamps (the sampling instants the driver reports: judged) and of the receipts here (shown: they
    add the transport and this process's own scheduling); median, p99, max."""
    limit_ms = JITTER_FRACTION * sample_time * 1e3
    expected = f"median |Δt − T̄| of the stamps < {limit_ms:g} ms"
    if len(arrivals_s) < 3:
        return Row("period jitter", False, "too few messages", expected)
    received = _deviations_ms(arrivals_s)
    stamped = _deviations_ms(stamps_s) if len(stamps_s) == len(arrivals_s) and np.ptp(stamps_s) > 0 else None
    judged = stamped if stamped is not None else received
    text = lambda d: f"median {np.percentile(d, 50):.2f} ms, p99 {np.percentile(d, 99):.2f} ms, max {d.max():.2f} ms"  # noqa: E731
    measured = (f"stamps {text(stamped)}; receipts {text(received)}" if stamped is not None
                else f"receipts (stamps unusable) {text(received)}")
    return Row("period jitter", bool(np.percentile(judged, 50) < limit_ms), measured, expected)


def check_stamps(stamps_ns: list[int], received_ns: list[int], monotonic_ns: list[int]) -> Row:
    """The header stamp: the system clock (ROS time) at the sample, increasing. ``received_ns``:
    the system clock at each receipt; ``monotonic_ns``: CLOCK_MONOTONIC at each receipt."""
    expected = f"system clock, increasing, median age < {STAMP_AGE_LIMIT_S * 1e3:g} ms"
    if not stamps_ns:
        return Row("stamp clock", False, "no /measurement received", expected)
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    age_s = float(np.median(np.asarray(received_ns, dtype=np.int64) - stamps)) / 1e9
    if not stamps.any():
        return Row("stamp clock", False, "unset (all 0)", expected)
    if np.any(np.diff(stamps) <= 0):
        return Row("stamp clock", False, f"{int(np.sum(np.diff(stamps) <= 0))} stamps not after the previous one",
                   expected)
    if abs(age_s) < STAMP_AGE_LIMIT_S:
        return Row("stamp clock", True, f"system clock, median age {age_s * 1e3:.2f} ms", expected)
    mono_age = float(np.median(np.asarray(monotonic_ns, dtype=np.int64) - stamps)) / 1e9
    if abs(mono_age) < STAMP_AGE_LIMIT_S:
        what = "the monotonic clock (steady time), not ROS time"
    elif stamps[0] < 10**9 * 86400 * 365:
        what = f"simulated time or a counter (first stamp {stamps[0] / 1e9:.3f} s)"
    else:
        what = f"the system clock {age_s:+.3f} s off"
    return Row("stamp clock", False, what, expected)


def step_lag(sent: np.ndarray, applied: np.ndarray, max_lag: int = MAX_LAG) -> tuple[int, float, float]:
    """(lag, correlation, gain): the lag ℓ (periods) at which the steps of the applied input
    Δapplied(i) follow those of the commanded Δsent(i − ℓ) best (Pearson correlation), and the
    least-squares gain Δapplied/Δsent there. ``sent[i]``: the u last published before
    measurement i arrived (its answer to i−1); ``applied[i]``: measurement i's applied input."""
    d_sent, d_applied = np.diff(np.asarray(sent, float)), np.diff(np.asarray(applied, float))
    best = (0, -math.inf, 0.0)
    for lag in range(0, max_lag + 1):
        a, s = d_applied[lag:], d_sent[:len(d_sent) - lag]
        if len(a) < 3 or not np.std(a) or not np.std(s):
            continue
        corr = float(np.corrcoef(a, s)[0, 1])
        if corr > best[1]:
            best = (lag, corr, float(np.dot(a, s) / np.dot(s, s)))
    return best


def check_step(sent: list[float], applied: list[float], amplitude: float) -> Row:
    expected = f"steps applied at lag {EXPECTED_LAG} (the u answering measurement k−1 acts in step k), " \
               f"correlation ≥ {MIN_CORRELATION:g}"
    if len(sent) < 10:
        return Row("input step", False, f"{len(sent)} measurements during the step", expected)
    lag, corr, gain = step_lag(np.asarray(sent), np.asarray(applied))
    if not math.isfinite(corr):
        return Row("input step", False, f"u_applied did not move with the ±{amplitude:g} A steps", expected)
    return Row("input step", lag == EXPECTED_LAG and corr >= MIN_CORRELATION,
               f"lag {lag}, correlation {corr:.2f}, gain {gain:.2f}", expected)


#: u_applied samples right after the last u whose median is what the last u gives (a held input).
HELD_SAMPLES = 3


def check_watchdog(last_u_s: float, times_s: list[float], applied: list[float], silence_s: float,
                   tolerance: float) -> Row:
    """After the last u (at ``last_u_s``): the driver goes on publishing and, within the silence,
    its applied input goes to 0 (|u_applied| ≤ tolerance) and stays there — or a stabiliser of the
    driver's own holds the robot (the plant loop's fallback, docs/safety.md): over the second half
    of the silence u_applied's mean is no longer, within the tolerance, what the last u gave
    (the median of the first :data:`HELD_SAMPLES` u_applied after it), which a driver without a
    watchdog, holding the last u, never shows."""
    expected = (f"u_applied → 0 (±{tolerance:g}) within {silence_s:g} s of the last u, or no longer the "
                f"last u (a fallback holding the robot), still publishing")
    after = [(t - last_u_s, a) for t, a in zip(times_s, applied) if t > last_u_s]
    if not after:
        return Row("watchdog", False, "no measurement after u stopped: the driver must run on its own clock",
                   expected)
    off = [abs(a) <= tolerance for _, a in after]
    if all(off):
        return Row("watchdog", False, "inconclusive: the last u was applied as 0 already", expected)
    if not off[-1]:
        tail = np.asarray([a for _, a in after[len(after) // 2:]], float)
        last = float(np.median([a for _, a in after[:HELD_SAMPLES]]))
        if len(after) >= 2 * HELD_SAMPLES and abs(float(tail.mean()) - last) > tolerance:
            return Row("watchdog", True, f"a fallback holds the robot: u_applied {tail.min():.3g}…{tail.max():.3g} A "
                       f"over the last {after[-1][0] - after[len(after) // 2][0]:.2f} s of the silence, not the "
                       f"{last:.3g} A of the last u", expected)
        held = after[-1][1]
        return Row("watchdog", False,
                   f"no watchdog: u_applied still {held:.3g} A {after[-1][0]:.2f} s after the last u", expected)
    first_off = len(off)
    while first_off > 0 and off[first_off - 1]:
        first_off -= 1
    return Row("watchdog", True, f"motor off {after[first_off][0]:.3f} s after the last u, "
               f"{len(after)} measurements in the silence", expected)


def format_table(rows: list[Row]) -> str:
    """The rows as a Markdown table (readable in a terminal, pastable into docs)."""
    cell = lambda text: text.replace("|", "\\|")  # noqa: E731 - |θ| in a cell is no column
    lines = ["| row | verdict | measured | expected |", "|---|---|---|---|"]
    lines += [f"| {cell(r.name)} | {r.verdict} | {cell(r.measured)} | {cell(r.expected)} |" for r in rows]
    return "\n".join(lines)


__all__ = ["Row", "not_run", "check_layout", "check_theta", "check_rate", "check_jitter", "check_stamps",
           "step_lag", "check_step", "check_watchdog", "format_table"]
