"""Scalar step kernels of the offline simulator: the loop of :mod:`.simulation`, one row at a time.

Plain Python over float64 numpy arrays, written in numba's nopython subset and compiled with
``numba.njit(cache=True)`` (no fastmath: IEEE operations, no reassociation, no FMA
contraction) when numba imports; otherwise the same functions run interpreted, with the same
numbers, slower. ``DEADZONE_ES_NUMBA=0`` in the environment forces the interpreted form.

**Bit for bit with the step objects.** :class:`.WheelPlant`, :class:`.LqgController` and
:class:`.ExtremumSeeker` (with :class:`.MoppEstimator`, :class:`.MovingSum`, :class:`.Dither`)
— what the nodes run — perform exactly the float operations of these kernels in the same
order: every matrix–vector product is the left-to-right sum ``M[i,0] x[0] + M[i,1] x[1] + …``
(:func:`.plant.ordered_product` in the objects, :func:`_row_product` here), a moving sum's
re-sum on wrap is the left-to-right sum of its buffer, and the dither is the same cosine table
(computed once by numpy and passed in). Multiplication commutes exactly and elementwise numpy
operations are correctly rounded, so the two paths agree to the last bit
(``tests/test_kernels.py``). numpy's ``maximum``/``minimum``/``sign`` propagate NaN; so do
:func:`_maximum`, :func:`_minimum`, :func:`_sign` (Python's ``max``/``min`` would not).

State layout of one seeker row: ``seeker_f = [Σθ² (cost window), Σ d2·J (MOPP window), δ̂, δ]``
and ``seeker_i = [k, cost-window index, MOPP-window index]``.
"""

from __future__ import annotations

import logging
import math
import os
import time

import numpy as np

_log = logging.getLogger(__name__)

try:  # numba is optional: without it (or with DEADZONE_ES_NUMBA=0) the kernels run interpreted
    if os.environ.get("DEADZONE_ES_NUMBA", "1") == "0":
        raise ImportError("disabled by DEADZONE_ES_NUMBA=0")
    import numba
except Exception:          # not installed, or broken (e.g. built for another numpy): run interpreted
    numba = None

#: True when the kernels below are numba-compiled functions (``.py_func`` is the Python source).
COMPILED = numba is not None
#: Why caching of the compiled code is off (None when it is on, or when nothing is compiled).
CACHE_PROBLEM: str | None = None


def _jit(function=None, *, inline: bool = True):
    """``numba.njit(cache=True)``; without a writable cache directory, ``njit`` without a cache
    (one log line: the kernels are then compiled in every process that uses them).

    ``inline``: the kernel is inlined into its jitted callers (numba IR level), so the fused
    loop makes no function calls per step (a call passes each array with reference counting)."""
    global CACHE_PROBLEM
    if function is None:
        return lambda f: _jit(f, inline=inline)
    if numba is None:
        return function
    options = {"inline": "always"} if inline else {}
    try:
        return numba.njit(cache=True, **options)(function)
    except Exception as exc:          # numba: "cannot cache function ...: no locator available"
        if CACHE_PROBLEM is None:
            CACHE_PROBLEM = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            _log.warning("numba cannot cache the simulator kernels (%s); compiling them in this "
                         "process (set NUMBA_CACHE_DIR to a writable directory to keep them)", CACHE_PROBLEM)
        return numba.njit(cache=False, **options)(function)


# -- elementwise helpers: numpy's semantics, NaN included -------------------------------------------
@_jit
def _maximum(a, b):
    """np.maximum(a, b) for floats: NaN if either is NaN; b when a == b (as numpy: ±0)."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a > b else b


@_jit
def _minimum(a, b):
    """np.minimum(a, b) for floats: NaN if either is NaN; b when a == b (as numpy: ±0)."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a < b else b


@_jit
def _sign(v):
    """np.sign(v): −1, +0 (for ±0), +1, NaN for NaN."""
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return v if v != v else 0.0


@_jit
def _row_product(M, i, x):
    """(M x)_i = M[i,0] x[0] + M[i,1] x[1] + … summed left to right (the objects'
    :func:`.plant.ordered_product`)."""
    acc = M[i, 0] * x[0]
    for j in range(1, M.shape[1]):
        acc = acc + M[i, j] * x[j]
    return acc


@_jit
def _dot(v, x):
    """v · x summed left to right."""
    acc = v[0] * x[0]
    for j in range(1, v.shape[0]):
        acc = acc + v[j] * x[j]
    return acc


@_jit
def moving_sum_push(buffer, state_f, slot, state_i, index_slot, value):
    """One push of :class:`.MovingSum`: S ← S + (v − buffer[i]), buffer[i] ← v; on wrap S is
    re-summed left to right from the buffer. S lives in ``state_f[slot]``, i in
    ``state_i[index_slot]``. Returns S."""
    i = state_i[index_slot]
    total = state_f[slot] + (value - buffer[i])
    buffer[i] = value
    i += 1
    if i == buffer.shape[0]:
        i = 0
        total = buffer[0]
        for j in range(1, buffer.shape[0]):
            total = total + buffer[j]
    state_i[index_slot] = i
    state_f[slot] = total
    return total


# -- the plant (Fig 2.5) ----------------------------------------------------------------------------
@_jit
def plant_measure(x, C, y):
    """y = C x (no input: the models without feedthrough), into ``y``."""
    for i in range(C.shape[0]):
        y[i] = _row_product(C, i, x)


@_jit
def plant_step(x, A, B, C, D, feedthrough, theta_index, true_dead_zone, actuator_limit, u, y, scratch):
    """One plant sample, in place: u_s = sat(u) to ±actuator_limit, u_a = D_δ(u_s) (eq 2.1, as
    u_s − min(max(u_s, −δ), δ)), y(k) = C x + D u_a, x(k+1) = A x + B u_a (the discrete model of
    §4.3). Writes y(k) into ``y`` and x(k+1) into ``x``; returns (u_a, θ(k))."""
    saturated = _minimum(_maximum(u, -actuator_limit), actuator_limit)
    u_applied = saturated - _minimum(_maximum(saturated, -true_dead_zone), true_dead_zone)
    theta = x[theta_index]
    for i in range(C.shape[0]):
        acc = _row_product(C, i, x)
        if feedthrough:
            acc = acc + u_applied * D[i]
        y[i] = acc
    for i in range(A.shape[0]):
        scratch[i] = _row_product(A, i, x) + u_applied * B[i]
    for i in range(A.shape[0]):
        x[i] = scratch[i]
    return u_applied, theta


# -- the controller: LQG (§4.3, eq 4.13) and the dead-zone inverse (Fig 2.6) -------------------------
@_jit
def controller_command(x_hat, K, C, M, current, y, delta, excitation, has_excitation, scratch):
    """u(k) = D̂_δ(v), v = −K x̂ + r¹(k) (eqs 4.13, 2.2: D̂_δ(v) = v + δ sign(v)); r¹ is added only
    when ``has_excitation``. The ``current`` form first corrects x̂(k|k−1) to x̂(k|k) with y(k):
    x̂ ← x̂ + M (y − C x̂) (``scratch`` holds the innovation). Updates ``x_hat`` in place."""
    if current:
        for i in range(C.shape[0]):
            scratch[i] = y[i] - _row_product(C, i, x_hat)
        for i in range(M.shape[0]):
            x_hat[i] = x_hat[i] + _row_product(M, i, scratch)
    v = -_dot(x_hat, K)
    if has_excitation:
        v = v + excitation
    return v + delta * _sign(v)


@_jit
def controller_update(x_hat, A, B, C, D, feedthrough, L, current, kalman_applied, y, u_command, u_applied,
                      innovation, scratch):
    """x̂(k+1|k) with u_f = u_a (``kalman_applied``) or u: predictive,
    x̂ ← (A x̂ + B u_f) + L (y − C x̂ − D u_f); current, x̂ ← A x̂ + B u_f (x̂ is x̂(k|k) already)."""
    u_f = u_applied if kalman_applied else u_command
    if not current:
        for i in range(C.shape[0]):
            acc = y[i] - _row_product(C, i, x_hat)
            if feedthrough:
                acc = acc - u_f * D[i]
            innovation[i] = acc
    for i in range(A.shape[0]):
        acc = _row_product(A, i, x_hat) + u_f * B[i]
        if not current:
            acc = acc + _row_product(L, i, innovation)
        scratch[i] = acc
    for i in range(A.shape[0]):
        x_hat[i] = scratch[i]


# -- the extremum seeker with the MOPP estimator (§3.1) -----------------------------------------------
@_jit
def seeker_step(theta, cost_buffer, mopp_buffer, state_f, state_i, cosine, amplitude, gain, phase,
                start_step, delta_hat_min, delta_hat_max, continuous):
    """Consume θ(k); return (δ(k+1), δ̂(k+1), J(k), ξ(k)).

    J(k) = sqrt(max(Σθ², 0)/N) over the last N samples (eq 3.3, N terms); active from
    ``start_step`` (≥ 0) on; ξ(k) = Σ d2(j) J(j) / L over the MOPP window, d2(k) =
    a cos(2π(k − φ)/L) (eqs 3.9–3.11; ``continuous``: the window fills from k = 0, else it is
    emptied at the start and filled only while active); δ̂(k+1) = min(max(δ̂ − K ξ, δ̂_min),
    δ̂_max) (eq 3.15 with the anti-windup clamp of the state); δ(k+1) = δ̂(k+1) + a cos(2π(k+1)/L)
    while active (eqs 3.4, 3.5), δ̂(k+1) otherwise."""
    k = state_i[0]
    window = cost_buffer.shape[0]
    period = mopp_buffer.shape[0]
    total = moving_sum_push(cost_buffer, state_f, 0, state_i, 1, theta * theta)
    cost = math.sqrt(_maximum(total, 0.0) / window)
    active = start_step >= 0 and k >= start_step
    if active and k == start_step and not continuous:
        for j in range(period):
            mopp_buffer[j] = 0.0
        state_f[1] = 0.0
    if active or continuous:
        phase_index = (k - phase) % period
        if phase_index < 0:
            phase_index += period
        gradient = moving_sum_push(mopp_buffer, state_f, 1, state_i, 2,
                                   amplitude * cosine[phase_index] * cost) / period
    else:
        gradient = 0.0
    if active:
        state_f[2] = _minimum(_maximum(state_f[2] - gain * gradient, delta_hat_min), delta_hat_max)
    k += 1
    state_i[0] = k
    if start_step >= 0 and k >= start_step:
        state_f[3] = state_f[2] + amplitude * cosine[k % period]
    else:
        state_f[3] = state_f[2]
    return state_f[3], state_f[2], cost, gradient


# -- the fused loop ---------------------------------------------------------------------------------
@_jit(inline=False)
def run_rows(A, B, C, D, feedthrough, theta_index, true_dead_zone, actuator_limit, x,
             Ac, Bc, Cc, Dc, controller_feedthrough, K, L, M, current, kalman_applied, x_hat,
             excitation, has_excitation,
             cosine, amplitude, gain, phase, start_step, delta_hat_min, delta_hat_max, continuous,
             cost_buffer, mopp_buffer, seeker_f, seeker_i,
             steps, tilt_limit, y_o,
             theta_o, u_o, ua_o, r_o, d_o, dh_o, j_o, g_o):
    """``steps`` samples of the loop of :func:`.simulation.run_loop` for every row (rows are
    independent: each runs on its own, one after the other), in its order per step k::

        u(k) = command(δ(k)[, y(k)]); u_a(k), y(k), θ(k) = plant(u(k)); update(y, u, u_a);
        δ(k+1), δ̂(k+1), J(k), ξ(k) = seeker(θ(k))

    recording y and the series of :data:`SERIES` (θ, u, u_a, r¹, δ(k), δ̂(k+1), J, ξ). As ``run_loop``, the batch stops after the
    first step k at which some row has |θ(k)| > ``tilt_limit`` (or NaN): a row runs only up
    to the earliest such step found so far. State arrays (x, x̂, windows, seeker state) are
    updated in place. Returns (steps done, k of the stop or −1)."""
    rows = x.shape[0]
    n = A.shape[0]
    nc = Ac.shape[0]
    p = C.shape[0]
    y = np.zeros(p)
    y_measured = np.zeros(p)
    plant_scratch = np.zeros(n)
    innovation = np.zeros(Cc.shape[0])
    controller_scratch = np.zeros(nc)
    limit = steps
    stop = -1
    for r in range(rows):
        xr = x[r]
        xh = x_hat[r]
        cost_r = cost_buffer[r]
        mopp_r = mopp_buffer[r]
        sf = seeker_f[r]
        si = seeker_i[r]
        dz = true_dead_zone[r]
        a = amplitude[r]
        g = gain[r]
        for k in range(limit):
            delta = sf[3]
            r1 = excitation[k] if has_excitation else 0.0
            if current:
                plant_measure(xr, C, y_measured)
            u = controller_command(xh, K, Cc, M, current, y_measured, delta, r1, has_excitation, innovation)
            u_applied, theta = plant_step(xr, A, B, C, D, feedthrough, theta_index, dz, actuator_limit, u, y,
                                          plant_scratch)
            controller_update(xh, Ac, Bc, Cc, Dc, controller_feedthrough, L, current, kalman_applied, y, u,
                              u_applied, innovation, controller_scratch)
            _, delta_hat, cost, gradient = seeker_step(theta, cost_r, mopp_r, sf, si, cosine, a, g, phase,
                                                       start_step, delta_hat_min, delta_hat_max, continuous)
            theta_o[r, k] = theta
            u_o[r, k] = u
            ua_o[r, k] = u_applied
            r_o[r, k] = r1
            for i in range(p):
                y_o[r, k, i] = y[i]
            d_o[r, k] = delta
            dh_o[r, k] = delta_hat
            j_o[r, k] = cost
            g_o[r, k] = gradient
            if not abs(theta) <= tilt_limit:        # also true for NaN
                limit = k + 1
                stop = k
                break
    return limit, stop


#: The series :func:`run_rows` writes, in the order of its last arguments (after ``y_o``). A
#: series of the topology table that is not here makes the simulator run the step objects for
#: it (``compiled_unsupported`` names it; ``path="compiled"`` refuses with that line).
SERIES = ("theta", "u", "u_applied", "excitation", "delta", "delta_hat", "cost", "gradient")

KERNELS = (plant_measure, plant_step, controller_command, controller_update, moving_sum_push, seeker_step,
           run_rows)


def warm_up() -> float:
    """Compile the kernels (or load them from numba's cache) with a two-step run; returns the
    seconds it took (0 when interpreted)."""
    if not COMPILED:
        return 0.0
    start = time.perf_counter()
    n, p, steps, rows = 2, 1, 2, 1
    f2, f1, f3 = np.zeros((n, n)), np.zeros(n), np.zeros((rows, steps, p))
    run_rows(f2, f1, np.zeros((p, n)), np.zeros(p), False, 0, np.zeros(rows), np.inf, np.zeros((rows, n)),
             f2, f1, np.zeros((p, n)), np.zeros(p), False, f1, np.zeros((n, p)), np.zeros((n, p)), False, True,
             np.zeros((rows, n)), np.zeros(steps), False,
             np.ones(4), np.zeros(rows), np.zeros(rows), 0, 0, 0.0, 1.0, True,
             np.zeros((rows, 2)), np.zeros((rows, 4)), np.zeros((rows, 4)), np.zeros((rows, 3), np.int64),
             steps, np.inf, f3, *(np.zeros((rows, steps)),) * len(SERIES))
    return time.perf_counter() - start


__all__ = ["COMPILED", "CACHE_PROBLEM", "SERIES", "KERNELS", "plant_measure", "plant_step", "controller_command",
           "controller_update", "moving_sum_push", "seeker_step", "run_rows", "warm_up"]
