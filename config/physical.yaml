# deadzone_es_ros — the thesis experiment (Novita, "Extremum Seeking for Dead-Zone
# Compensation", Kanazawa Univ.), every number in one place.
#
# ROS 2 parameter file: nodes load it with `--ros-args --params-file config/physical.yaml`;
# the offline tools (`deadzone-es simulate --config config/physical.yaml`) read the same
# keys.  `/**` applies to every node; each node declares only the keys it uses.
# YAML 1.1 is used by rcl: quote strings such as 'y', 'on', 'no'.
/**:
  ros__parameters:
    model: physical                 # physical | clmoesp
    sample_time: 0.01               # Ts [s], §4.3
    true_dead_zone: 2.0             # δ of the actuator dead-zone D_δ, §4.4.1
    tilt_limit: 1.0                 # |θ| [rad] above which the plant stops the experiment
    process_noise_std: 0.0          # optional input noise on the plant, std [A]; 0 = deterministic
    measurement_noise_std: 0.0      # optional sensor noise, std; 0 = deterministic
    seed: 0                         # seed of the optional noise

    physical:                       # Table 4.1 and eqs 4.1–4.9 / A.1–A.11 (Appendix D form of E)
      M: 0.071                      # wheel mass [kg]
      m: 0.5392                     # body mass [kg]
      J_p: 2.160e-3                 # body inertia [kg m²]
      J_t: 8.632e-5                 # wheel inertia [kg m²]
      J_m: 1.30e-7                  # motor inertia [kg m²]
      l: 0.1073                     # axle to body centre of mass [m]
      r_t: 0.02485                  # wheel radius [m]
      c: 1.0e-4                     # viscous friction [N m s]
      K_t: 2.79e-3                  # torque constant [N m / A]
      gear_ratio: 30.0              # i
      efficiency: 0.75              # η
      gravity: 9.81                 # g [m/s²] (not in Table 4.1)
      theta_state: 0                # θ = x1
      initial_state: [0.01, 0.0, 0.0, 0.0]   # x0 = [θ φ θ̇ φ̇](0), §4.4.2

    clmoesp:                        # identified model, §4.2.2, as printed (row-major 5×5, 5×1, 2×5, 2×1)
      A: [1.0033, -0.0298, 0.0157, -0.0061, -0.0324,
          0.0079, 0.9102, -0.2941, -0.0299, 0.0013,
          -0.0030, 0.1140, 0.2547, -0.0970, 0.0403,
          -0.0027, 0.0123, -0.1012, 1.0675, 0.0177,
          0.0003, -0.0023, 0.2437, 0.0403, 0.9341]
      B: [-1.2453, 0.3671, -0.1786, 0.0710, -0.0063]
      C: [-0.0796, -0.2888, -0.0025, 0.0075, -0.2407,
          0.0148, -0.2744, -0.8751, -0.1124, 0.2605]
      D: [-0.0108, 0.0401]
      theta_state: 4                # θ = x5: see README, "Which signal is θ in the CL-MOESP model"
      initial_state: [0.01, 0.0, 0.0, 0.0, 0.0]   # x0 = [0.01 0 0 0]ᵀ as printed in §4.5.1, padded to 5 states

    controller:                     # discrete LQG, §4.3 and Appendix D
      state_weight: 1.0             # Q = q I_n
      input_weight: 1.0             # R
      process_noise_cov: 1.0        # W (enters through B, and D when D ≠ 0)
      measurement_noise_cov: 1.0e-4 # V = v I (0.01² I)
      estimator_form: predictive    # predictive x̂(k|k-1) | current x̂(k|k) (D = 0 only)
      kalman_input: applied         # applied: D_δ(u) the plant received | command: u

    extremum_seeker:                # §3.1 and §4.4.2
      amplitude: 0.0625             # a = 1/16
      period: 1800                  # L [samples], dither and MOPP window
      gain: 3.0                     # K
      phase: 100                    # φ [samples]
      cost_window: 180              # N [samples]
      start_time: 200.0             # ES on at t [s]; negative = never
      delta_hat_initial: 0.0        # δ̂(0)
      delta_hat_min: 0.0            # anti-windup bounds on the integrator state
      delta_hat_max: 10.0
      mopp_fill: continuous         # continuous: MOPP window fills from k = 0 | restart: empty at ES start
      stale_periods: 20             # θ silent this many periods (200 ms) -> freeze adaptation (nodes)

    simulation:
      t_end: 1000.0                 # [s]
