"""The parameter table: every parameter of the experiment, its type, range and default.

One table serves the offline tools and the nodes. The defaults are the thesis's values
(Table 4.1, §4.2.2, §4.3, §4.4.2), so a parameter file only needs the keys it changes and a
parameter added later never breaks an existing file or bag. The nodes declare each of their
parameters from :data:`PARAMETERS` (description, range, default); the offline tools validate
with :func:`check_value`, so a bad value gets the same one-line message in both.

Names are the dotted ROS parameter names (``extremum_seeker.gain`` is ``gain`` under
``extremum_seeker:`` in a parameter file). No YAML, no files here: see
:mod:`deadzone_es_ros.io.parameter_files`.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

from . import parameter_spec
from .errors import ConfigError
from .estimators import ESTIMATORS
from .models import MODELS, model_presets
from .parameter_spec import ParameterSpec, register_parameters
from .topology import MODES

_INF = math.inf


_PLANT, _CTRL, _ES = ("plant",), ("controller",), ("extremum_seeker",)
_PLANT_CTRL = ("plant", "controller")
_ALL = ("plant", "controller", "extremum_seeker")


def _model_names() -> tuple[str, ...]:
    return tuple(MODELS)


def _design_model_names() -> tuple[str, ...]:
    return ("",) + tuple(MODELS)


def _estimator_names() -> tuple[str, ...]:
    return tuple(ESTIMATORS)


def _physical(name: str, default: float, description: str, positive: bool = True) -> ParameterSpec:
    return ParameterSpec(f"physical.{name}", "double", default, description, 0.0, _INF, positive,
                         nodes=_PLANT_CTRL)


PARAMETERS: list[ParameterSpec] = [
    # -- the loop ---------------------------------------------------------------------------
    ParameterSpec("sample_time", "double", 0.01, "sampling period Ts [s] (§4.3)", 0.0, 1.0, True, nodes=_ALL),
    ParameterSpec("mode", "string", "lockstep",
                  "lockstep: one plant step per u, simulated time; realtime: a wall-clock loop at 1/Ts",
                  choices=MODES, nodes=_ALL),
    ParameterSpec("observers", "integer", 0,
                  "lockstep: extra subscribers (recorder, monitor) each publisher waits for before the first step",
                  0, 1000, nodes=_ALL),
    ParameterSpec("observer_nodes", "string", "",
                  "lockstep: comma-separated names of observer nodes (e.g. recorder, /graph_observer; a "
                  "relative name is in this node's namespace) that must be among the subscribers of every "
                  "output before the first message, so that another subscriber (a monitor) cannot stand in "
                  "for one and leave it a step short; '' = only count them (observers)", nodes=_ALL),
    ParameterSpec("match_timeout", "double", 0.0,
                  "seconds a node waits for its graph peers to match before it gives up; 0 = as long as it "
                  "takes (it spins meanwhile and says every 5 s what it waits for)", 0.0, 86400.0,
                  nodes=_ALL),
    # -- the plant (the robot, or its model) --------------------------------------------------
    ParameterSpec("plant.model", "string", "physical",
                  "model of the plant: physical (Table 4.1), clmoesp (§4.2.2) or nonlinear (A.1-A.2 twin)",
                  choices=_model_names, nodes=_PLANT_CTRL),
    ParameterSpec("plant.driver", "string", "simulated",
                  "what the plant node steps: simulated = the plant.model behind the true dead-zone; or a robot "
                  "driver, 'path/to/file.py:factory' or 'package.module:factory', factory(config, options) -> "
                  "PlantDriver (deadzone_es_ros/core/driver.py); the plant loop's watchdog, saturation and tilt "
                  "stop apply to either", nodes=_PLANT),
    ParameterSpec("plant.driver_options", "string", "",
                  "options of plant.driver, 'key=value,key=value' (the factory gets them as a dict of strings); "
                  "'' = none", nodes=_PLANT),
    ParameterSpec("true_dead_zone", "double", 2.0, "dead-zone width delta of the actuator D_delta [A] (§4.4.1)",
                  0.0, 100.0, nodes=_PLANT),
    ParameterSpec("tilt_limit", "double", 1.0, "|theta| [rad] at which the plant stops the run", 0.0, 10.0,
                  True, nodes=_PLANT),
    ParameterSpec("process_noise_std", "double", 0.0, "std of the plant's input noise [A]; 0 = deterministic",
                  0.0, 100.0, nodes=_PLANT),
    ParameterSpec("measurement_noise_std", "double", 0.0, "std of the sensor noise; 0 = deterministic",
                  0.0, 100.0, nodes=_PLANT),
    ParameterSpec("seed", "integer", 0, "seed of the plant's noise", 0, 2**31 - 1, nodes=_PLANT),
    ParameterSpec("plant.dead_zone_schedule", "string", "",
                  "drift of the true dead-zone: offset added to true_dead_zone (nonlinear twin: to both "
                  "plant.dead_zone_positive/negative), items separated by ';': "
                  "'step T D' (jump by D at T s), 'ramp T0 T1 R' (R per s from T0 to T1 s), "
                  "'random T0 T1 N D SEED' (N seeded steps of +-D in [T0, T1)); '' = none (the thesis)",
                  nodes=_PLANT),
    ParameterSpec("command_timeout", "double", 0.1,
                  "real time: no valid u for this long [s] and the plant applies u = 0 (motor off) until u "
                  "returns (a watchdog, as ros2_control's command timeouts)", 0.0, 60.0, True, nodes=_PLANT),
    ParameterSpec("plant.on_command_loss", "string", "fallback",
                  "real time: what the plant applies once its watchdog finds no valid u for command_timeout, "
                  "after the controller has been in charge: fallback = its own LQG without compensation "
                  "(designed on controller.design_model, its filter following every tick) holds the robot "
                  "until u returns (a controller restart does not tip it); motor_off = u = 0 (the robot "
                  "falls); before the first u the motor is off either way", choices=("fallback", "motor_off"),
                  nodes=_PLANT),
    ParameterSpec("plant.late_window", "double", 1.0,
                  "real time: the sliding window [s] over which the plant's late-control rate (ticks without "
                  "a fresh answer to the last measurement) is watched; its warning and recovery are logged "
                  "once each", 0.0, 3600.0, True, nodes=_PLANT),
    ParameterSpec("plant.late_warn_fraction", "double", 0.1,
                  "real time: late controls over plant.late_window at or above this fraction log a warning "
                  "(the loop is falling behind)", 0.0, 1.0, True, nodes=_PLANT),
    ParameterSpec("plant.late_recover_fraction", "double", 0.02,
                  "real time: after a warning, the late-control fraction over plant.late_window back at or "
                  "below this logs the recovery (must be below plant.late_warn_fraction)", 0.0, 1.0,
                  nodes=_PLANT),
    ParameterSpec("actuator_limit", "double", 20.0,
                  "|u| [A] the actuator can apply (motor current limit): u beyond it is saturated; above the "
                  "thesis runs' peak of 6.8 A", 0.0, 1e6, True, nodes=_PLANT),
    # -- the nonlinear twin (plant.model: nonlinear, core/twin.py); every non-ideality off by default --
    ParameterSpec("plant.substeps", "integer", 4, "nonlinear plant: RK4 steps per sample Ts (input held, ZOH)",
                  1, 1000, nodes=_PLANT),
    ParameterSpec("plant.dead_zone_positive", "double", -1.0,
                  "nonlinear plant: dead-zone width delta+ for u > 0 [A]; -1 = true_dead_zone", -1.0, 100.0,
                  nodes=_PLANT),
    ParameterSpec("plant.dead_zone_negative", "double", -1.0,
                  "nonlinear plant: dead-zone width delta- for u < 0 [A]; -1 = true_dead_zone", -1.0, 100.0,
                  nodes=_PLANT),
    ParameterSpec("plant.coulomb_friction", "double", 0.0,
                  "nonlinear plant: Coulomb friction tau_c at the wheel [N m] (tau_c tanh(dphi/friction_velocity))",
                  0.0, 10.0, nodes=_PLANT),
    ParameterSpec("plant.friction_velocity", "double", 0.5,
                  "nonlinear plant: |dphi| [rad/s] over which the Coulomb friction is regularised (tanh)",
                  0.0, 1000.0, True, nodes=_PLANT),
    ParameterSpec("plant.viscous_friction", "double", 0.0,
                  "nonlinear plant: viscous wheel friction [N m s] added to physical.c (also in its linearisation)",
                  0.0, 10.0, nodes=_PLANT_CTRL),
    ParameterSpec("plant.input_delay", "integer", 0,
                  "nonlinear plant: transport delay of the input [whole samples]: u_a(k) = D(u(k - d))",
                  0, 1000, nodes=_PLANT),
    ParameterSpec("plant.encoder_counts", "integer", 0,
                  "nonlinear plant: encoder counts per revolution of phi (quantisation of y1); 0 = exact",
                  0, 2**31 - 1, nodes=_PLANT),
    ParameterSpec("plant.gyro_noise_density", "double", 0.0,
                  "nonlinear plant: gyro white noise density [rad/s/sqrt(Hz)] (per-sample std = it / sqrt(Ts))",
                  0.0, 10.0, nodes=_PLANT),
    ParameterSpec("plant.gyro_bias", "double", 0.0, "nonlinear plant: gyro bias at start [rad/s]", -10.0, 10.0,
                  nodes=_PLANT),
    ParameterSpec("plant.gyro_bias_walk", "double", 0.0,
                  "nonlinear plant: gyro bias random walk [rad/s^2/sqrt(Hz)]", 0.0, 10.0, nodes=_PLANT),
    ParameterSpec("plant.theta_source", "string", "state",
                  "nonlinear plant: the theta the robot reports (seeker's J, tilt stop): state = exact, gyro = "
                  "integrated gyro, complementary = complementary filter of gyro and accelerometer tilt",
                  choices=("state", "gyro", "complementary"), nodes=_PLANT),
    ParameterSpec("plant.complementary_alpha", "double", 0.98,
                  "nonlinear plant: complementary filter weight of the integrated gyro", 0.0, 1.0, nodes=_PLANT),
    ParameterSpec("plant.accel_noise_std", "double", 0.0,
                  "nonlinear plant: white noise of the accelerometer tilt [rad] (theta_source: complementary)",
                  0.0, 10.0, nodes=_PLANT),
    ParameterSpec("simulation.t_end", "double", 1000.0, "length of a run [s]", 0.0, 1e7, True, nodes=_PLANT),
    # -- real-time measures of the node processes (mode realtime; ros/realtime.py) ---------------
    ParameterSpec("realtime.priority", "integer", 0,
                  "real time: SCHED_FIFO priority (1-99) of every thread of the node process, where the OS "
                  "permits (root, CAP_SYS_NICE or an rtprio limit; refused = normal priority, logged); 0 = "
                  "normal scheduling (the default: a robot deployment opts in)", 0, 99, nodes=_ALL),
    ParameterSpec("realtime.cpu", "integer", -1,
                  "real time: pin the node process to this CPU (sched_setaffinity), where permitted; -1 = any "
                  "CPU (the default)", -1, 4095, nodes=_ALL),
    ParameterSpec("realtime.lock_memory", "bool", False,
                  "real time: mlockall(current and future) so the loop never waits on a page fault, where "
                  "permitted (CAP_IPC_LOCK or a memlock limit); false = off (the default)", nodes=_ALL),
    ParameterSpec("realtime.gc", "string", "freeze",
                  "real time: garbage collector: freeze = gc.freeze() after start-up (start-up objects are "
                  "never scanned again) and automatic collection off: the plant collects after each step, "
                  "the controller and the seeker after each answer, long before the next input; "
                  "default = Python's collector untouched",
                  choices=("freeze", "default"), nodes=_ALL),
    ParameterSpec("realtime.switch_interval", "double", 0.0001,
                  "real time: GIL switch interval [s] (sys.setswitchinterval): how long a thread holding the "
                  "GIL keeps a waiting one (the plant's loop, the executor) waiting; Python's 0.005 alone "
                  "breaks a 0.5 ms timing; 0 = leave Python's default", 0.0, 0.1, nodes=_ALL),
    ParameterSpec("realtime.wake_margin", "double", 0.0,
                  "real time: the plant's loop sleeps (clock_nanosleep, absolute deadlines t0 + k Ts) until "
                  "this long [s] before each deadline and waits out the rest awake, so a late wake-up of the "
                  "OS does not delay the step; for SCHED_FIFO (realtime.priority > 0), e.g. 0.0003; at normal "
                  "priority a busy wait gets the thread preempted on a loaded host, hence 0 = sleep to the "
                  "deadline (the default)", 0.0, 0.01, nodes=_PLANT),
    # -- the physical model, Table 4.1 (E in the Appendix D form) -----------------------------
    _physical("M", 0.071, "wheel mass M [kg]"),
    _physical("m", 0.5392, "body mass m [kg]"),
    _physical("J_p", 2.160e-3, "body inertia J_p [kg m^2]"),
    _physical("J_t", 8.632e-5, "wheel inertia J_t [kg m^2]"),
    _physical("J_m", 1.30e-7, "motor inertia J_m [kg m^2]"),
    _physical("l", 0.1073, "axle to body centre of mass l [m]"),
    _physical("r_t", 0.02485, "wheel radius r_t [m]"),
    _physical("c", 1.0e-4, "viscous friction c [N m s]", positive=False),
    _physical("K_t", 2.79e-3, "torque constant K_t [N m/A]"),
    _physical("gear_ratio", 30.0, "gear ratio i"),
    ParameterSpec("physical.efficiency", "double", 0.75, "gear efficiency eta", 0.0, 1.0, True,
                  nodes=_PLANT_CTRL),
    _physical("gravity", 9.81, "gravity g [m/s^2] (not in Table 4.1)"),
    ParameterSpec("physical.theta_state", "integer", 0, "index of theta in the physical model's state", 0, 3,
                  nodes=_PLANT_CTRL),
    ParameterSpec("physical.initial_state", "double_array", (0.01, 0.0, 0.0, 0.0),
                  "x(0) = [theta phi dtheta dphi](0) of the physical model (§4.4.2)", nodes=_PLANT_CTRL),
    # -- the CL-MOESP identified model, §4.2.2, as printed -------------------------------------
    ParameterSpec("clmoesp.A", "double_array", (
        1.0033, -0.0298, 0.0157, -0.0061, -0.0324,
        0.0079, 0.9102, -0.2941, -0.0299, 0.0013,
        -0.0030, 0.1140, 0.2547, -0.0970, 0.0403,
        -0.0027, 0.0123, -0.1012, 1.0675, 0.0177,
        0.0003, -0.0023, 0.2437, 0.0403, 0.9341), "CL-MOESP A, row-major n x n", nodes=_PLANT_CTRL),
    ParameterSpec("clmoesp.B", "double_array", (-1.2453, 0.3671, -0.1786, 0.0710, -0.0063),
                  "CL-MOESP B, n x 1", nodes=_PLANT_CTRL),
    ParameterSpec("clmoesp.C", "double_array", (
        -0.0796, -0.2888, -0.0025, 0.0075, -0.2407,
        0.0148, -0.2744, -0.8751, -0.1124, 0.2605), "CL-MOESP C, row-major p x n", nodes=_PLANT_CTRL),
    ParameterSpec("clmoesp.D", "double_array", (-0.0108, 0.0401), "CL-MOESP D, p x 1", nodes=_PLANT_CTRL),
    ParameterSpec("clmoesp.theta_state", "integer", 4,
                  "index of theta in the CL-MOESP state (x5: README, 'Which signal is theta')", 0, 63,
                  nodes=_PLANT_CTRL),
    ParameterSpec("clmoesp.initial_state", "double_array", (0.01, 0.0, 0.0, 0.0, 0.0),
                  "x(0) of the CL-MOESP model (§4.5.1, padded to 5 states)", nodes=_PLANT_CTRL),
    # -- the controller: discrete LQG, §4.3 and Appendix D --------------------------------------
    ParameterSpec("controller.design_model", "string", "",
                  "model the LQG is designed on; empty = the plant's model (plant.model)",
                  choices=_design_model_names, nodes=_PLANT_CTRL),
    ParameterSpec("controller.state_weight", "double", 1.0, "LQR state weight q (Q = q I)", 0.0, _INF, True,
                  nodes=_PLANT_CTRL),
    ParameterSpec("controller.input_weight", "double", 1.0, "LQR input weight R", 0.0, _INF, True, nodes=_PLANT_CTRL),
    ParameterSpec("controller.process_noise_cov", "double", 1.0, "Kalman process noise covariance W",
                  0.0, _INF, True, nodes=_PLANT_CTRL),
    ParameterSpec("controller.measurement_noise_cov", "double", 1.0e-4,
                  "Kalman measurement noise covariance V = v I (0.01^2)", 0.0, _INF, True, nodes=_PLANT_CTRL),
    ParameterSpec("controller.estimator_form", "string", "predictive",
                  "Kalman estimator form: predictive x(k|k-1), or current x(k|k) (offline, D = 0 only)",
                  choices=("predictive", "current"), nodes=_CTRL),
    ParameterSpec("controller.kalman_input", "string", "applied",
                  "input fed to the Kalman filter: applied = D_delta(u) the plant received (a current "
                  "sensor, or the simulator); command = u; compensator_model = D_delta_hat(u), the command "
                  "through the compensator's own dead-zone model (no sensor needed: docs/kalman_input.md)",
                  choices=("applied", "command", "compensator_model"), nodes=_CTRL),
    ParameterSpec("controller.measurement_limit", "double", 1000.0,
                  "|y| beyond this (any entry of /measurement: the outputs and u_applied) is not physically "
                  "plausible: the sample is rejected like a non-finite one (counted; the filter update is "
                  "skipped); the thesis runs stay below 5", 0.0, 1e12, True, nodes=_CTRL),
    # -- identification: the excitation r1 the controller adds (Appendix B, core/excitation.py) --
    ParameterSpec("excitation.kind", "string", "none",
                  "excitation r1 added to the LQG output before the dead-zone inverse: none, prbs or multisine",
                  choices=("none", "prbs", "multisine"), nodes=_CTRL),
    ParameterSpec("excitation.amplitude", "double", 1.0, "excitation level: prbs +-a, multisine RMS a [A]",
                  0.0, 100.0, True, nodes=_CTRL),
    ParameterSpec("excitation.clock_period", "integer", 1, "prbs: samples each level is held", 1, 10**6,
                  nodes=_CTRL),
    ParameterSpec("excitation.band_low", "double", 0.1, "multisine: lowest frequency [Hz]", 0.0, 1e4, True,
                  nodes=_CTRL),
    ParameterSpec("excitation.band_high", "double", 10.0, "multisine: highest frequency [Hz]", 0.0, 1e4, True,
                  nodes=_CTRL),
    ParameterSpec("excitation.components", "integer", 20, "multisine: number of sines", 1, 10**4, nodes=_CTRL),
    ParameterSpec("excitation.seed", "integer", 0, "seed of the excitation (prbs levels, multisine phases)",
                  0, 2**31 - 1, nodes=_CTRL),
    ParameterSpec("excitation.start_time", "double", 0.0, "excitation on at this time [s]", 0.0, 1e7,
                  nodes=_CTRL),
    ParameterSpec("excitation.stop_time", "double", -1.0, "excitation off at this time [s]; negative = never",
                  -1e7, 1e7, nodes=_CTRL),
    # -- a model identified from a recording (deadzone-es identify; defaults: the clmoesp ones) --
    ParameterSpec("identified.A", "double_array", (
        1.0033, -0.0298, 0.0157, -0.0061, -0.0324,
        0.0079, 0.9102, -0.2941, -0.0299, 0.0013,
        -0.0030, 0.1140, 0.2547, -0.0970, 0.0403,
        -0.0027, 0.0123, -0.1012, 1.0675, 0.0177,
        0.0003, -0.0023, 0.2437, 0.0403, 0.9341),
                  "identified A, row-major n x n (deadzone-es identify writes it)", nodes=_PLANT_CTRL),
    ParameterSpec("identified.B", "double_array", (-1.2453, 0.3671, -0.1786, 0.0710, -0.0063), "identified B, n x 1",
                  nodes=_PLANT_CTRL),
    ParameterSpec("identified.C", "double_array", (
        -0.0796, -0.2888, -0.0025, 0.0075, -0.2407,
        0.0148, -0.2744, -0.8751, -0.1124, 0.2605), "identified C, row-major p x n",
                  nodes=_PLANT_CTRL),
    ParameterSpec("identified.D", "double_array", (-0.0108, 0.0401), "identified D, p x 1",
                  nodes=_PLANT_CTRL),
    ParameterSpec("identified.theta_state", "integer", 4,
                  "index of the state the plant reports as theta when the identified model is the plant",
                  0, 63, nodes=_PLANT_CTRL),
    ParameterSpec("identified.initial_state", "double_array", (0.01, 0.0, 0.0, 0.0, 0.0),
                  "x(0) of the identified model when it is the plant", nodes=_PLANT_CTRL),
    # -- the extremum seeker, §3.1 and §4.4.2 ----------------------------------------------------
    ParameterSpec("extremum_seeker.estimator", "string", "mopp",
                  "gradient estimator: mopp = demodulation + mean over the perturbation period (§3.1); hpf = "
                  "high-/low-pass demodulation; newton = Newton ES (gradient and Hessian from the dither); "
                  "lsq = sliding least-squares slope of J against delta; secant = hold-and-measure over "
                  "whole limit-cycle periods, secant step toward J = 0; edge = the secant's holds with the noise of J "
                  "measured, significant moves only, least compensation where J is flat, tracking "
                  "(docs/extremum_seeking.md)",
                  choices=_estimator_names, nodes=_ES),
    ParameterSpec("extremum_seeker.amplitude", "double", 0.0625, "dither amplitude a", 0.0, 100.0, True,
                  nodes=_ES),
    ParameterSpec("extremum_seeker.period", "integer", 1800, "dither and MOPP period L [samples]", 2, 10**7,
                  nodes=_ES),
    ParameterSpec("extremum_seeker.gain", "double", 3.0, "integrator gain K", 0.0, 1e6, nodes=_ES),
    ParameterSpec("extremum_seeker.phase", "integer", 100, "demodulation phase phi [samples]", 0, 10**7,
                  nodes=_ES),
    ParameterSpec("extremum_seeker.cost_window", "integer", 180, "RMS cost window N [samples]", 1, 10**7,
                  nodes=_ES),
    ParameterSpec("extremum_seeker.start_time", "double", 200.0, "ES on at this time [s]; negative = never",
                  -1e7, 1e7, nodes=_ES),
    ParameterSpec("extremum_seeker.delta_hat_initial", "double", 0.0, "initial estimate delta_hat(0)",
                  -100.0, 100.0, nodes=_ES),
    ParameterSpec("extremum_seeker.delta_hat_min", "double", 0.0, "lower anti-windup bound on delta_hat",
                  -100.0, 100.0, nodes=_ES),
    ParameterSpec("extremum_seeker.delta_hat_max", "double", 10.0, "upper anti-windup bound on delta_hat",
                  -100.0, 100.0, nodes=_ES),
    ParameterSpec("extremum_seeker.mopp_fill", "string", "continuous",
                  "MOPP window policy: continuous (fills from k = 0) or restart (empty at ES start)",
                  choices=("continuous", "restart"), nodes=_ES),
    ParameterSpec("extremum_seeker.stale_periods", "integer", 20,
                  "theta silent for this many periods freezes adaptation (real time)", 1, 10**6, nodes=_ES),
    ParameterSpec("extremum_seeker.state_file", "string", "",
                  "file the seeker keeps its estimate in (written every second and at exit, atomically): "
                  "a restarted seeker resumes from it instead of delta_hat(0); ~/reset is the way back; "
                  "empty = off (runs stay reproducible)", nodes=_ES),
    ParameterSpec("extremum_seeker.theta_limit", "double", 10.0,
                  "|theta| beyond this is not physically plausible: the sample is rejected like a non-finite "
                  "one (J, xi and delta_hat stay finite)", 0.0, 1e6, True, nodes=_ES),
    # -- gradient estimators beyond the thesis (core/estimators.py, README: Extremum seeking beyond the thesis) ------
    ParameterSpec("extremum_seeker.auto_tune", "bool", False,
                  "true: measure the limit-cycle period and J(delta_hat0) from theta before the ES starts and "
                  "derive the estimator's windows from them (secant: hold period; lsq: window); false: as set", nodes=_ES),
    ParameterSpec("extremum_seeker.auto_window", "double", 10.0,
                  "auto_tune: seconds of theta before the ES start the period is measured from", 0.0, 1e5, True,
                  nodes=_ES),
    ParameterSpec("extremum_seeker.highpass_ratio", "double", 0.5,
                  "hpf: first-order high-pass cutoff on J, as a fraction of the dither frequency 1/L",
                  0.0, 100.0, True, nodes=_ES),
    ParameterSpec("extremum_seeker.lowpass_ratio", "double", 0.5,
                  "hpf, newton: first-order low-pass cutoff after demodulation, fraction of 1/L",
                  0.0, 100.0, True, nodes=_ES),
    ParameterSpec("extremum_seeker.riccati_rate", "double", 0.5,
                  "newton: rate of the Riccati filter for the inverse Hessian, fraction of 1/L",
                  0.0, 100.0, True, nodes=_ES),
    ParameterSpec("extremum_seeker.gamma_max", "double", 100.0,
                  "newton: bound on the inverse-Hessian estimate Gamma (a V-shaped J has no Hessian)",
                  0.0, 1e9, True, nodes=_ES),
    ParameterSpec("extremum_seeker.lsq_window", "integer", 0,
                  "lsq: sliding window [samples] of the least-squares fit J ~ delta; 0 = L (auto_tune: "
                  "whole limit-cycle periods >= L)", 0, 10**7, nodes=_ES),
    ParameterSpec("extremum_seeker.hold_period", "integer", 0,
                  "secant: period P [samples] of a hold; 0 = the cost window N (auto_tune: measured)",
                  0, 10**7, nodes=_ES),
    ParameterSpec("extremum_seeker.hold_settle", "double", 0.5,
                  "secant: settling part of each hold, in periods P, before J is measured", 0.0, 100.0,
                  nodes=_ES),
    ParameterSpec("extremum_seeker.hold_measure", "integer", 1,
                  "secant: measuring part of each hold, in whole periods P (RMS of theta over them)", 1, 1000,
                  nodes=_ES),
    ParameterSpec("extremum_seeker.hold_tolerance", "double", 0.0,
                  "secant: > 0 = measure block after block until two consecutive J agree within this relative "
                  "tolerance (periodic steady state reached); 0 = one block", 0.0, 10.0, nodes=_ES),
    ParameterSpec("extremum_seeker.hold_max", "integer", 8,
                  "secant: most measuring blocks per hold (hold_tolerance > 0)", 1, 10**4, nodes=_ES),
    ParameterSpec("extremum_seeker.probe_step", "double", 0.5,
                  "secant: the first probe is delta_hat0 + probe_step (toward delta_hat_max)", 0.0, 100.0, True,
                  nodes=_ES),
    ParameterSpec("extremum_seeker.step_limit", "double", 2.0,
                  "secant, edge: largest move of delta_hat per hold", 0.0, 100.0, True, nodes=_ES),
    ParameterSpec("extremum_seeker.significance", "double", 0.01,
                  "edge: one-sided level at which a difference of J between holds counts (its noise "
                  "measured from repeated blocks); smaller = fewer moves on noise", 0.0, 0.5, True, nodes=_ES),
    ParameterSpec("extremum_seeker.edge_margin", "double", 0.04,
                  "edge: delta_hat settles this far above the edge where J starts to rise", 0.0, 10.0,
                  nodes=_ES),
    ParameterSpec("extremum_seeker.watch_holds", "integer", 3,
                  "edge: after this many quiet holds at the edge, re-measure 1.5*edge_margin below it "
                  "(follows a dead-zone that shrinks)", 1, 10**6, nodes=_ES),
    ParameterSpec("extremum_seeker.edge_slope", "double", 0.025,
                  "edge: prior steep-side slope dJ/d(delta_hat) below the edge (model knowledge: the static "
                  "map's, scripts/static_cost_map; 0.025 physical, the clmoesp preset 0.057); one point below "
                  "then gives the edge, a learned slope is kept within a factor 2 of it; 0 = none, learned "
                  "from two points below (model-free)", 0.0, 1e6, nodes=_ES),
    ParameterSpec("extremum_seeker.edge_drift_max", "double", 0.0,
                  "edge: largest drift rate of the edge [per s] the seeker tracks: successive edge estimates "
                  "that agree on a line (a drift of at least edge_margin) give a rate, clamped to this, and "
                  "delta_hat follows the predicted edge; estimates off the line drop the oldest, a jump of "
                  "3*edge_margin (a step) resets it; 0 = no rate (the edge re-measured only; robust.yaml 0.01)", 0.0, 1e3, nodes=_ES),
]

SPECS: dict[str, ParameterSpec] = {spec.name: spec for spec in PARAMETERS}


def _add(spec: ParameterSpec) -> None:
    """A row registered by an extension module (:func:`.parameter_spec.register_parameters`)."""
    if spec.name in SPECS:
        raise ConfigError(f"parameter {spec.name!r} is registered twice")
    PARAMETERS.append(spec)
    SPECS[spec.name] = spec


parameter_spec.attach(_add)      # rows registered before this table existed, then every later one

#: Names of earlier versions, read from old parameter files and bags: old name -> new name.
RENAMED: dict[str, str] = {"model": "plant.model"}


def specs_for(node: str) -> tuple[ParameterSpec, ...]:
    """The parameters a node declares."""
    return tuple(spec for spec in PARAMETERS if node in spec.nodes)


def defaults() -> dict[str, Any]:
    """``{name: default}`` for every parameter (the thesis's physical-model experiment)."""
    return {spec.name: spec.default for spec in PARAMETERS}


def canonical_names(params: Mapping[str, Any]) -> dict[str, Any]:
    """``params`` with names of earlier versions (:data:`RENAMED`) under their current name.

    A current name given alongside its old one wins.
    """
    out = {RENAMED.get(name, name): value for name, value in params.items() if name in RENAMED}
    out.update({name: value for name, value in params.items() if name not in RENAMED})
    return out


def check_value(spec: ParameterSpec, value: Any) -> Any:
    """Type- and range-check one value; return it normalised (float/int/str/tuple)."""
    where = f"parameter '{spec.name}'"
    if spec.kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if spec.kind == "string":
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        allowed = spec.allowed()
        if allowed and value not in allowed:
            shown = ", ".join(repr(c) if c == "" else c for c in allowed)
            raise ConfigError(f"{where}: {value!r} is not one of {shown}")
        return value
    if spec.kind == "double_array":
        if not isinstance(value, (list, tuple)) or not value:
            raise ConfigError(f"{where}: expected a non-empty list of numbers, got {value!r}")
        items = []
        for item in value:
            if isinstance(item, bool) or not isinstance(item, (int, float)) or not math.isfinite(item):
                raise ConfigError(f"{where}: every entry must be a finite number, got {item!r}")
            if isinstance(item, int):
                raise ConfigError(f"{where}: write {item}.0, not {item}: rcl reads a list with an integer "
                                  "entry as an integer array")
            items.append(float(item))
        return tuple(items)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: expected a number, got {value!r}")
    if spec.kind == "double" and isinstance(value, int):
        # rcl types an unquoted 3 as an integer and the node would refuse it: refuse it here too.
        raise ConfigError(f"{where}: write {value}.0, not {value}: a double parameter needs a decimal point")
    if spec.kind == "integer":
        if isinstance(value, float):
            if not value.is_integer():
                raise ConfigError(f"{where}: must be an integer, got {value!r}")
            value = int(value)
    else:
        value = float(value)
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{where}: must be finite, got {value!r}")
    low, high = spec.minimum, spec.maximum
    if low is not None and (value < low or (spec.exclusive_minimum and value == low)):
        relation = ">" if spec.exclusive_minimum else ">="
        raise ConfigError(f"{where}: must be {relation} {low:g}, got {value!r}")
    if high is not None and value > high:
        raise ConfigError(f"{where}: must be <= {high:g}, got {value!r}")
    return value


def check_parameters(params: Mapping[str, Any], fill_defaults: bool = True) -> dict[str, Any]:
    """Check a flat ``{name: value}`` map: old names renamed, unknown names refused, each value
    type- and range-checked; missing parameters take their default (``fill_defaults``): the
    presets of the chosen ``plant.model`` (core.models.model_presets), else the table's."""
    params = canonical_names(params)
    for name in params:
        if name not in SPECS:
            raise ConfigError(f"parameter '{name}' is unknown{did_you_mean(name)}")
    values = defaults() if fill_defaults else {}
    if fill_defaults:
        values.update(model_presets(params.get("plant.model", SPECS["plant.model"].default)))
    for name, value in params.items():
        values[name] = check_value(SPECS[name], value)
    return values


def did_you_mean(name: str) -> str:
    import difflib

    close = difflib.get_close_matches(name, list(SPECS), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


__all__ = ["ConfigError", "ParameterSpec", "register_parameters", "PARAMETERS", "SPECS", "RENAMED", "specs_for", "defaults",
           "canonical_names", "check_value", "check_parameters"]
