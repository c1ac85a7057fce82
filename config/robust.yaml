# Overlay: a seeker to leave running all day (issue 20, docs/extremum_seeking.md). Load it last:
#   deadzone-es simulate --config config/physical.yaml --config config/robust.yaml
#   ros2 run deadzone_es_ros extremum_seeker --ros-args --params-file config/physical.yaml --params-file config/robust.yaml
# The edge estimator holds delta for whole limit-cycle periods as fast.yaml's secant does, but it
# measures the noise of its own J (differences of repeated blocks), moves only on differences
# significant at the 1 % level, steps toward LESS compensation where J is flat within the noise,
# settles edge_margin above the edge where J starts to rise, and keeps re-measuring (and probing
# 2*edge_margin below) to follow a dead-zone that drifts; successive edge estimates that agree on a
# line give the edge's drift rate (at most edge_drift_max), and delta_hat follows the predicted edge. Its prior steep-side slope
# extremum_seeker.edge_slope comes from the parameter table (0.025, the physical model's static
# map) or the model's preset (clmoesp: 0.057); set it to 0 here for a model-free seeker. fast.yaml is kept as it was (its numbers
# and tests are unchanged); this file is the one for noisy sensors and long runs.
/**:
  ros__parameters:
    simulation:
      t_end: 120.0
    extremum_seeker:
      estimator: edge
      auto_tune: true
      auto_window: 10.0             # [s] of theta before the start: period and J(delta_hat0)
      start_time: 20.0              # [s]; the pre-ES window must fit before it
      gain: 1.0                     # fraction of each planned move taken
      hold_settle: 0.0              # [periods]: the first block is the settling one (>= 2 per hold)
      hold_measure: 1               # [periods] per measuring block
      hold_tolerance: 0.05          # relative tolerance of "the same J" (noise-free runs)
      hold_max: 4                   # at most 4 blocks per hold
      probe_step: 0.5               # first step down (doubled while J stays flat)
      step_limit: 2.0               # largest move of delta_hat per hold
      significance: 0.01            # one-sided level of a significant J difference
      edge_margin: 0.04             # settle this far above the edge
      watch_holds: 3                # quiet holds before a re-measurement below the edge
      edge_drift_max: 0.01          # [per s] largest drift rate of the edge tracked (0 = none)
