"""The nonlinear digital twin of the e-nuvo WHEEL: eqs A.1–A.2 integrated by RK4, with a real
robot's actuator and sensors (``plant.model: nonlinear``).

**Equations of motion** (thesis A.1, A.2, Table 4.1), x = [θ φ θ̇ φ̇]ᵀ, with W = (M+m)r_t² + J_t
and a = m l r_t::

    (W + a cosθ + iJ_m) θ̈ + (W + i²J_m) φ̈ − a sinθ θ̇² + c φ̇ + τ_f(φ̇)          = −η i K_t u_a   (A.1)
    (W + 2a cosθ + ml² + J_p + J_m) θ̈ + (W + a cosθ + iJ_m) φ̈ − a sinθ θ̇² − mgl sinθ = 0        (A.2)

The rows are those of the project's physical model (:func:`.models.physical_continuous_matrices`,
E in the Appendix D form: row 1 = A.1, row 2 = A.2) and so is the sign of the input
(B = −E⁻¹ζ), so that the Jacobian at the upright equilibrium (sinθ ≈ θ, cosθ ≈ 1, θ̇² ≈ 0,
A.3) *is* that model's A_c, B_c (eq 4.8) and its ZOH the discrete A, B of §4.3. These are the
Euler–Lagrange equations of T = ½ q̇ᵀ M(θ) q̇, V = m g l cosθ with q = [θ φ] (φ the wheel
relative to the body, where the motor torque acts), so with c = τ_f = 0 and u = 0 the energy
T + V is conserved (:func:`energy`).

**Integration.** Fixed-step classical RK4, ``plant.substeps`` steps per Ts, u_a held over the
period (ZOH, as the robot's motor driver does).

**Non-idealities**, each off by default (a plain ``nonlinear`` run has none):

* asymmetric dead-zone D(u) = u − min(max(u, −δ−), δ+) (eq 2.1 with δ+ ≠ δ−;
  ``plant.dead_zone_positive``/``_negative``, −1 = ``true_dead_zone``); with
  ``plant.dead_zone_schedule`` both widths drift by the linear plant's offset,
  δ±(k) = max(δ± + Δδ(k·Ts), 0) (:mod:`.dead_zone_schedule`, the same float operations);
* wheel friction τ_f = c_v φ̇ + τ_c tanh(φ̇/ω_ε) (viscous beyond Table 4.1's c; Coulomb,
  regularised over ω_ε so that a fixed-step integrator stays stable);
* an input transport delay of whole samples: u_a(k) = D(sat(u(k − d)));
* encoder quantisation of φ: y₁ = q round(φ/q), q = 2π/counts;
* gyro θ̇ + b + n (white noise density σ_g, so σ = σ_g/√Ts per sample; bias b(0) and bias
  random walk b ← b + σ_b √Ts w);
* θ as the firmware has it (``plant.theta_source``): the state, the integrated gyro, or a
  complementary filter θ̂ ← α (θ̂ + Ts g) + (1 − α)(θ + n_acc) (the accelerometer tilt is
  modelled as the true tilt plus white noise: its sensitivity to the body's own acceleration
  is not modelled). The seeker's θ (J, eq 3.3) and the tilt stop use this θ.

The noise is drawn from a numpy Generator per row, seeded ``seed`` in every row (common random
numbers: a batched row is the single run with its parameters), three normals a step
(gyro, bias walk, accelerometer) whenever any noise is on: reproducible, and the same numbers on
the object path (the nodes) and the compiled path (:func:`run_rows_twin`, the offline simulator),
which call the same kernels (:func:`twin_sense`, :func:`twin_actuate`), so the two agree bit for
bit.
"""

from __future__ import annotations

import copy
import math
from typing import Any, Mapping

import numpy as np

from .dead_zone_schedule import parse_schedule
from .errors import ConfigError
from .kernels import _jit, _maximum, _minimum, controller_command, controller_update, seeker_step
from .models import DiscreteSystem, WheelModel, _vector, physical_continuous_matrices, zero_order_hold

TABLE_KEYS = ("M", "m", "J_p", "J_t", "J_m", "l", "r_t", "c", "K_t", "gear_ratio", "efficiency", "gravity")
#: θ sources of the firmware: the state itself, the integrated gyro, a complementary filter
THETA_SOURCES = ("state", "gyro", "complementary")
#: the parameters of the non-idealities (all off by default) and their "off" values
NON_IDEAL_OFF = {"plant.dead_zone_positive": -1.0, "plant.dead_zone_negative": -1.0,
                 "plant.coulomb_friction": 0.0, "plant.viscous_friction": 0.0, "plant.input_delay": 0,
                 "plant.encoder_counts": 0, "plant.gyro_noise_density": 0.0, "plant.gyro_bias": 0.0,
                 "plant.gyro_bias_walk": 0.0, "plant.theta_source": "state", "plant.accel_noise_std": 0.0}
#: RK4's stability limit on the real axis is h|λ| ≈ 2.785; the friction slope must stay well inside
_RK4_MARGIN = 2.0

# P, the physical constants of the kernels
_W, _A, _IJM, _I2JM, _BODY, _MGL, _C, _ZETA, _COULOMB, _OMEGA = range(10)
# S, the sensor/actuator settings of the kernels
(_TS, _H, _SUBSTEPS, _SIG_G, _SIG_W, _SIG_A, _ALPHA, _QUANTUM, _SOURCE, _DELAY, _LIMIT) = range(11)


def table(params: Mapping[str, Any]) -> dict[str, float]:
    """Table 4.1 (``physical.*``) with c the total viscous friction (c + ``plant.viscous_friction``)."""
    t = {key: float(params[f"physical.{key}"]) for key in TABLE_KEYS}
    t["c"] = t["c"] + float(params.get("plant.viscous_friction", 0.0))
    return t


def constants(t: Mapping[str, float], coulomb: float = 0.0, friction_velocity: float = 1.0) -> np.ndarray:
    """The kernels' constant vector P from Table 4.1 symbols."""
    M, m, l, r = t["M"], t["m"], t["l"], t["r_t"]
    i = t["gear_ratio"]
    P = np.zeros(10)
    P[_W] = (M + m) * r**2 + t["J_t"]
    P[_A] = m * l * r
    P[_IJM] = i * t["J_m"]
    P[_I2JM] = i**2 * t["J_m"]
    P[_BODY] = m * l**2 + t["J_p"] + t["J_m"]
    P[_MGL] = m * t["gravity"] * l
    P[_C] = t["c"]
    P[_ZETA] = t["efficiency"] * i * t["K_t"]
    P[_COULOMB] = coulomb
    P[_OMEGA] = friction_velocity
    return P


# -- kernels (numba when available, the same Python otherwise; see kernels.py) ---------------------------
@_jit
def twin_accelerations(s, co, theta_dot, phi_dot, u, P):
    """(θ̈, φ̈) of A.1–A.2 at sinθ = s, cosθ = co for input u (project sign: the torque on φ is
    −η i K_t u); the 2×2 system E(θ) [θ̈ φ̈]ᵀ = r solved by Cramer's rule."""
    a_co = P[_A] * co
    e11 = P[_W] + a_co + P[_IJM]
    e12 = P[_W] + P[_I2JM]
    e21 = P[_W] + 2.0 * a_co + P[_BODY]
    centrifugal = P[_A] * s * theta_dot * theta_dot
    friction = P[_C] * phi_dot
    if P[_COULOMB] > 0.0:
        friction = friction + P[_COULOMB] * math.tanh(phi_dot / P[_OMEGA])
    r1 = -P[_ZETA] * u - friction + centrifugal
    r2 = P[_MGL] * s + centrifugal
    inverse = 1.0 / (e11 * e11 - e12 * e21)
    return (e11 * r1 - e12 * r2) * inverse, (e11 * r2 - e21 * r1) * inverse


# 1/(n(n−1)) of the nested Taylor series of sin and cos
_S3, _S5, _S7, _S9, _S11 = 1.0 / 6.0, 1.0 / 20.0, 1.0 / 42.0, 1.0 / 72.0, 1.0 / 110.0
_C4, _C6, _C8, _C10 = 1.0 / 12.0, 1.0 / 30.0, 1.0 / 56.0, 1.0 / 90.0


@_jit
def _rotate(s0, c0, theta, d):
    """(sin, cos) of θ + d from s0 = sin θ, c0 = cos θ: by the angle-addition formula with the
    Taylor series of sin d, cos d for |d| ≤ 0.1 (truncation below 3e-19, i.e. exact to rounding),
    by libm beyond (an RK4 stage moves θ by h θ̇/2 or h θ̇: 4 sin/cos per substep → 1)."""
    if abs(d) > 0.1:
        return math.sin(theta + d), math.cos(theta + d)
    d2 = d * d
    sd = d * (1.0 - d2 * _S3 * (1.0 - d2 * _S5 * (1.0 - d2 * _S7 * (1.0 - d2 * _S9 * (1.0 - d2 * _S11)))))
    cd = 1.0 - d2 * 0.5 * (1.0 - d2 * _C4 * (1.0 - d2 * _C6 * (1.0 - d2 * _C8 * (1.0 - d2 * _C10))))
    return s0 * cd + c0 * sd, c0 * cd - s0 * sd


@_jit
def twin_rk4(x, u, P, substeps, h):
    """x ← x(t + substeps·h) by classical RK4 with u held (ZOH), in place."""
    th = x[0]
    ph = x[1]
    thd = x[2]
    phd = x[3]
    half = 0.5 * h
    sixth = h / 6.0
    for _ in range(substeps):
        s0 = math.sin(th)
        c0 = math.cos(th)
        a1, b1 = twin_accelerations(s0, c0, thd, phd, u, P)
        thd2 = thd + half * a1
        phd2 = phd + half * b1
        s, co = _rotate(s0, c0, th, half * thd)
        a2, b2 = twin_accelerations(s, co, thd2, phd2, u, P)
        thd3 = thd + half * a2
        phd3 = phd + half * b2
        s, co = _rotate(s0, c0, th, half * thd2)
        a3, b3 = twin_accelerations(s, co, thd3, phd3, u, P)
        thd4 = thd + h * a3
        phd4 = phd + h * b3
        s, co = _rotate(s0, c0, th, h * thd3)
        a4, b4 = twin_accelerations(s, co, thd4, phd4, u, P)
        th = th + sixth * (((thd + 2.0 * thd2) + 2.0 * thd3) + thd4)
        ph = ph + sixth * (((phd + 2.0 * phd2) + 2.0 * phd3) + phd4)
        thd = thd + sixth * (((a1 + 2.0 * a2) + 2.0 * a3) + a4)
        phd = phd + sixth * (((b1 + 2.0 * b2) + 2.0 * b3) + b4)
    x[0] = th
    x[1] = ph
    x[2] = thd
    x[3] = phd


@_jit
def twin_sense(x, sensor_f, S, n_gyro, n_walk, n_acc, y):
    """The robot's sensors at step k: y = [encoder φ, gyro θ̇] into ``y``; returns θ as the
    firmware has it. ``sensor_f`` = [gyro bias b(k), firmware θ̂]; b advances to b(k+1)."""
    bias = sensor_f[0]
    gyro = x[2] + bias + S[_SIG_G] * n_gyro
    sensor_f[0] = bias + S[_SIG_W] * n_walk
    q = S[_QUANTUM]
    y[0] = q * math.floor(x[1] / q + 0.5) if q > 0.0 else x[1]
    y[1] = gyro
    if S[_SOURCE] == 0.0:
        return x[0]
    alpha = S[_ALPHA]
    estimate = alpha * (sensor_f[1] + S[_TS] * gyro) + (1.0 - alpha) * (x[0] + S[_SIG_A] * n_acc)
    sensor_f[1] = estimate
    return estimate


@_jit
def twin_actuate(x, delay_buffer, sensor_i, P, S, u, dz_positive, dz_negative):
    """Apply u(k): saturate, delay by d samples, asymmetric dead-zone, then integrate x to k+1;
    returns u_a(k). ``sensor_i`` = [delay buffer index]."""
    limit = S[_LIMIT]
    applied = _minimum(_maximum(u, -limit), limit)
    d = delay_buffer.shape[0]
    if d > 0:
        i = sensor_i[0]
        queued = delay_buffer[i]
        delay_buffer[i] = applied
        i += 1
        sensor_i[0] = 0 if i == d else i
        applied = queued
    u_applied = applied - _minimum(_maximum(applied, -dz_negative), dz_positive)
    twin_rk4(x, u_applied, P, int(S[_SUBSTEPS]), S[_H])
    return u_applied


@_jit(inline=False)
def run_rows_twin(P, S, x, sensor_f, delay_buffer, sensor_i, dz_positive, dz_negative, dz_offset, has_schedule,
                  noise, has_noise,
                  Ac, Bc, Cc, Dc, controller_feedthrough, K, L, M, current, kalman_input, x_hat,
                  excitation, has_excitation,
                  cosine, amplitude, gain, phase, start_step, delta_hat_min, delta_hat_max, continuous,
                  cost_buffer, mopp_buffer, seeker_f, seeker_i,
                  steps, tilt_limit, y_o,
                  theta_o, u_o, ua_o, r_o, d_o, dh_o, j_o, g_o):
    """:func:`.kernels.run_rows` with the twin as the plant: per step k, y(k), θ̂(k) = sense;
    u(k) = command(δ(k)[, y(k)]); u_a(k) = actuate(u(k)) (x → x(k+1)); update; seeker(θ̂(k)).
    With ``has_schedule`` step k's widths are max(δ± + dz_offset[k], 0) (:attr:`NonlinearWheelPlant.dead_zone_now`)."""
    rows = x.shape[0]
    y = np.zeros(2)
    innovation = np.zeros(Cc.shape[0])
    controller_scratch = np.zeros(Ac.shape[0])
    limit = steps
    stop = -1
    for r in range(rows):
        xr = x[r]
        sfr = sensor_f[r]
        buf = delay_buffer[r]
        sir = sensor_i[r]
        xh = x_hat[r]
        cost_r = cost_buffer[r]
        mopp_r = mopp_buffer[r]
        sf = seeker_f[r]
        si = seeker_i[r]
        dzp = dz_positive[r]
        dzn = dz_negative[r]
        a = amplitude[r]
        g = gain[r]
        for k in range(limit):
            delta = sf[3]
            r1 = excitation[k] if has_excitation else 0.0
            if has_noise:
                theta = twin_sense(xr, sfr, S, noise[r, k, 0], noise[r, k, 1], noise[r, k, 2], y)
            else:
                theta = twin_sense(xr, sfr, S, 0.0, 0.0, 0.0, y)
            u = controller_command(xh, K, Cc, M, current, y, delta, r1, has_excitation, innovation)
            if has_schedule:
                u_applied = twin_actuate(xr, buf, sir, P, S, u, _maximum(dzp + dz_offset[k], 0.0),
                                         _maximum(dzn + dz_offset[k], 0.0))
            else:
                u_applied = twin_actuate(xr, buf, sir, P, S, u, dzp, dzn)
            controller_update(xh, Ac, Bc, Cc, Dc, controller_feedthrough, L, current, kalman_input, y, u,
                              u_applied, delta, innovation, controller_scratch)
            _, delta_hat, cost, gradient = seeker_step(theta, cost_r, mopp_r, sf, si, cosine, a, g, phase,
                                                       start_step, delta_hat_min, delta_hat_max, continuous)
            theta_o[r, k] = theta
            u_o[r, k] = u
            ua_o[r, k] = u_applied
            r_o[r, k] = r1
            y_o[r, k, 0] = y[0]
            y_o[r, k, 1] = y[1]
            d_o[r, k] = delta
            dh_o[r, k] = delta_hat
            j_o[r, k] = cost
            g_o[r, k] = gradient
            if not abs(theta) <= tilt_limit:        # also true for NaN
                limit = k + 1
                stop = k
                break
    return limit, stop


# -- the linearisation and the model family -------------------------------------------------------------
def linearised_continuous(params: Mapping[str, Any]):
    """The twin's Jacobian at the upright equilibrium: the physical model (A.10) with c the total
    viscous friction (Coulomb friction, non-smooth, is left out)."""
    return physical_continuous_matrices(table(params))


def linearised_model(params: Mapping[str, Any]) -> WheelModel:
    """The twin's linearisation at upright, ZOH at Ts: the ``nonlinear`` family's WheelModel (what an
    LQG designed on ``controller.design_model: nonlinear`` uses; = the physical model when
    ``plant.viscous_friction`` is 0)."""
    A, B, C, D = linearised_continuous(params)
    Ts = params["sample_time"]
    Ad, Bd = zero_order_hold(A, B, Ts)
    x0 = _vector(params, "physical.initial_state", 4)
    if int(params["physical.theta_state"]) != 0:
        raise ConfigError("parameter 'physical.theta_state': the nonlinear plant's θ is state 0 (x = [θ φ θ̇ φ̇])")
    return WheelModel("nonlinear", DiscreteSystem(Ad, Bd, C, D, Ts), 0, ("phi", "theta_dot"), x0)


def energy(x: np.ndarray, params: Mapping[str, Any]) -> np.ndarray:
    """T + V = ½ q̇ᵀ M(θ) q̇ + m g l cos θ, q = [θ φ]; rows of x = [θ φ θ̇ φ̇]."""
    P = constants(table(params))
    x = np.atleast_2d(x)
    th, thd, phd = x[:, 0], x[:, 2], x[:, 3]
    m_tt = P[_W] + 2 * P[_A] * np.cos(th) + P[_BODY]
    m_tp = P[_W] + P[_A] * np.cos(th) + P[_IJM]
    m_pp = P[_W] + P[_I2JM]
    return 0.5 * (m_tt * thd**2 + 2 * m_tp * thd * phd + m_pp * phd**2) + P[_MGL] * np.cos(th)


def derivative(x, u: float, params: Mapping[str, Any]) -> np.ndarray:
    """ẋ = f(x, u) of the twin (Python, for tests and scipy's solve_ivp)."""
    v = check_twin(params)
    P = constants(table(params), v["coulomb"], v["friction_velocity"])
    a, b = twin_accelerations(math.sin(x[0]), math.cos(x[0]), float(x[2]), float(x[3]), float(u), P)
    return np.array([x[2], x[3], a, b])


# -- checks ---------------------------------------------------------------------------------------------
def check_twin(params: Mapping[str, Any]) -> dict[str, Any]:
    """The twin's settings from the flat parameter map, cross-checked; a ConfigError names the parameter.

    The non-idealities need ``plant.model: nonlinear``; the Coulomb friction's regularisation
    must leave the RK4 substep stable (h · slope · |∂φ̈/∂τ| < 2)."""
    model = params.get("plant.model", "physical")
    if model != "nonlinear":
        for name, off in NON_IDEAL_OFF.items():
            if name in params and params[name] != off:
                raise ConfigError(f"parameter '{name}': a non-ideality of the nonlinear twin; it needs "
                                  f"plant.model: nonlinear (the plant is {model!r})")
        return {}
    for name in ("process_noise_std", "measurement_noise_std"):
        if params.get(name, 0.0):
            raise ConfigError(f"parameter '{name}': not modelled by the nonlinear plant; use its sensor and "
                              "actuator parameters (plant.gyro_noise_density, plant.encoder_counts, ...)")
    Ts = float(params["sample_time"])
    substeps = int(params["plant.substeps"])
    t = table(params)
    coulomb = float(params["plant.coulomb_friction"])
    omega = float(params["plant.friction_velocity"])
    P = constants(t, coulomb, omega)
    h = Ts / substeps
    if coulomb > 0.0:
        e11 = P[_W] + P[_A] + P[_IJM]
        e12 = P[_W] + P[_I2JM]
        e21 = P[_W] + 2 * P[_A] + P[_BODY]
        gain = abs(e21 / (e11 * e11 - e12 * e21))         # |∂φ̈/∂r1| at upright
        stiffness = h * (coulomb / omega + t["c"]) * gain
        if stiffness > _RK4_MARGIN:
            raise ConfigError(f"parameter 'plant.friction_velocity': {omega:g} rad/s makes the Coulomb friction "
                              f"too stiff for RK4 at h = {h:g} s (h·slope·gain = {stiffness:.2f} > {_RK4_MARGIN:g}); "
                              f"raise it above {h * coulomb * gain / (_RK4_MARGIN - h * t['c'] * gain):.3g} rad/s "
                              "or raise plant.substeps")
    if int(params["physical.theta_state"]) != 0:
        raise ConfigError("parameter 'physical.theta_state': the nonlinear plant's θ is state 0 (x = [θ φ θ̇ φ̇])")
    return {"P": P, "Ts": Ts, "h": h, "substeps": substeps, "coulomb": coulomb, "friction_velocity": omega}


# -- the step object ------------------------------------------------------------------------------------
class NonlinearWheelPlant:
    """The twin behind the WheelPlant interface (``measure``/``step``/``theta``/``reset``, batched
    rows): ``step(u)`` returns (u_a(k), y(k), θ̂(k)) and advances x by RK4 over one Ts.

    ``model`` is the twin's linearisation (:func:`linearised_model`): its C gives the outputs
    [φ, θ̇], and it is what an LQG designed on ``nonlinear`` uses.
    """

    process_noise_std = 0.0
    measurement_noise_std = 0.0

    def __init__(self, params: Mapping[str, Any], true_dead_zone, batch: int = 1):
        v = check_twin(params)
        self.model = linearised_model(params)
        self.batch = batch
        self.true_dead_zone = true_dead_zone
        self._P = v["P"]
        Ts = v["Ts"]
        self.actuator_limit = float(params["actuator_limit"])
        counts = int(params["plant.encoder_counts"])
        source = params["plant.theta_source"]
        S = np.zeros(11)
        S[_TS], S[_H], S[_SUBSTEPS] = Ts, v["h"], v["substeps"]
        S[_SIG_G] = float(params["plant.gyro_noise_density"]) / math.sqrt(Ts)
        S[_SIG_W] = float(params["plant.gyro_bias_walk"]) * math.sqrt(Ts)
        S[_SIG_A] = float(params["plant.accel_noise_std"]) if source == "complementary" else 0.0
        S[_ALPHA] = float(params["plant.complementary_alpha"]) if source == "complementary" else 1.0
        S[_QUANTUM] = 2.0 * math.pi / counts if counts > 0 else 0.0
        S[_SOURCE] = float(THETA_SOURCES.index(source))
        S[_LIMIT] = self.actuator_limit
        self._S = S
        self.has_noise = bool(S[_SIG_G] or S[_SIG_W] or S[_SIG_A])
        self.delay = int(params["plant.input_delay"])
        self._bias0 = float(params["plant.gyro_bias"])
        self._seed = int(params["seed"])
        rows = np.ones(batch)
        positive, negative = float(params["plant.dead_zone_positive"]), float(params["plant.dead_zone_negative"])
        self.dead_zone_positive = positive * rows if positive >= 0 else np.broadcast_to(true_dead_zone, (batch,)) * 1.0
        self.dead_zone_negative = negative * rows if negative >= 0 else np.broadcast_to(true_dead_zone, (batch,)) * 1.0
        # the drift of the true dead-zone (core/dead_zone_schedule.py): the same offset Δδ(k) the linear
        # plant adds to its δ, added here to both widths (the asymmetry δ+ − δ− is kept)
        self.dead_zone_schedule = parse_schedule(params.get("plant.dead_zone_schedule", ""))
        self.sample_time = Ts
        self.k = 0                 # index of the next step (the schedule's clock)
        self._x0 = np.asarray(self.model.initial_state, dtype=float)
        self.x = np.zeros((batch, 4))
        self.sensor_f = np.zeros((batch, 3))      # [gyro bias, firmware θ̂, θ̂ of the sensed step]
        self.delay_buffer = np.zeros((batch, self.delay))
        self.sensor_i = np.zeros((batch, 1), dtype=np.int64)
        self._y = np.zeros((batch, 2))
        self.reset()

    def reset(self) -> None:
        self.x[:] = self._x0
        self.k = 0
        self.sensor_f[:, 0] = self._bias0
        self.sensor_f[:, 1] = self._x0[0]          # the firmware starts from the true tilt (calibrated)
        self.sensor_f[:, 2] = self._x0[0]
        self.delay_buffer[:] = 0.0
        self.sensor_i[:] = 0
        # every row draws the same stream (common random numbers): a batched study row is the
        # single run with its parameter, and rows differ by the parameter only
        self._rngs = [np.random.default_rng(self._seed) for _ in range(self.batch)]
        self._sensed = False

    def _noise(self, r: int):
        return self._rngs[r].standard_normal(3) if self.has_noise else (0.0, 0.0, 0.0)

    def _sense(self) -> None:
        if self._sensed:
            return
        y = np.zeros(2)
        for r in range(self.batch):
            n = self._noise(r)
            self.sensor_f[r, 2] = twin_sense(self.x[r], self.sensor_f[r], self._S, n[0], n[1], n[2], y)
            self._y[r] = y
        self._sensed = True

    @property
    def dead_zone_now(self) -> tuple[np.ndarray, np.ndarray]:
        """(δ+, δ−) the next step applies, per row: max(width + Δδ(k·Ts), 0) with the schedule's
        offset (the linear plant's :meth:`.DeadZoneSchedule.width`), the widths themselves without one."""
        if self.dead_zone_schedule is None:
            return self.dead_zone_positive, self.dead_zone_negative
        k, Ts = self.k, self.sample_time
        return (self.dead_zone_schedule.width(self.dead_zone_positive, k, Ts),
                self.dead_zone_schedule.width(self.dead_zone_negative, k, Ts))

    @property
    def theta(self) -> np.ndarray:
        """θ̂(k) as the firmware has it (the state's θ for ``theta_source: state``)."""
        self._sense()
        return self.sensor_f[:, 2].copy()

    @property
    def true_theta(self) -> np.ndarray:
        return self.x[:, 0].copy()

    def measure(self) -> np.ndarray:
        """y(k) = [encoder φ, gyro θ̇] before the input acts (drawn once per step)."""
        self._sense()
        return self._y.copy()

    def step(self, u):
        """Apply u(k); return (u_a(k), y(k), θ̂(k)) and advance x to k+1."""
        u = np.broadcast_to(np.asarray(u, dtype=float), (self.batch,))
        self._sense()
        u_applied = np.empty(self.batch)
        theta = self.sensor_f[:, 2].copy()
        y = self._y.copy()
        positive, negative = self.dead_zone_now
        for r in range(self.batch):
            u_applied[r] = twin_actuate(self.x[r], self.delay_buffer[r], self.sensor_i[r], self._P, self._S,
                                        float(u[r]), float(positive[r]), float(negative[r]))
        self.k += 1
        self._sensed = False
        return u_applied, y, theta

    def compiled_noise(self, steps: int) -> np.ndarray:
        """The next ``steps`` draws of every row (from copies: the object is not advanced)."""
        if not self.has_noise:
            return np.zeros((1, 1, 3))
        return np.ascontiguousarray(np.stack([copy.deepcopy(g).standard_normal((steps, 3)) for g in self._rngs]))


__all__ = ["NonlinearWheelPlant", "THETA_SOURCES", "NON_IDEAL_OFF", "check_twin", "linearised_model",
           "linearised_continuous", "energy", "derivative", "twin_accelerations", "twin_rk4", "twin_sense",
           "twin_actuate", "run_rows_twin"]
