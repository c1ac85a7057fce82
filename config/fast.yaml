# Overlay: fast dead-zone tuning on BOTH models (issue #8, README: Extremum seeking beyond the thesis). Load it last:
#   deadzone-es simulate --config config/physical.yaml --config config/fast.yaml
#   deadzone-es simulate --config config/physical.yaml --config config/clmoesp.yaml --config config/fast.yaml
#   ros2 run deadzone_es_ros extremum_seeker --ros-args --params-file config/physical.yaml --params-file config/fast.yaml
# The secant estimator holds delta for whole limit-cycle periods, measures J = RMS(theta) once the
# loop has reached its periodic steady state (two consecutive periods agree within 5 %), and jumps
# delta_hat to where the secant through the measured points reaches J = 0. With auto_tune the
# limit-cycle period (1.71 s physical, 3.30 s CL-MOESP) and J(delta_hat0) are measured from the
# 10 s of theta before the ES starts, so nothing here is robot-specific.
/**:
  ros__parameters:
    simulation:
      t_end: 60.0
    extremum_seeker:
      estimator: secant
      auto_tune: true
      auto_window: 10.0             # [s] of theta before the start: period and J(delta_hat0)
      start_time: 20.0              # [s]; the pre-ES window must fit before it
      gain: 1.0                     # secant: fraction of the secant step taken
      hold_settle: 0.5              # [periods] before the first measuring block
      hold_measure: 1               # [periods] per measuring block
      hold_tolerance: 0.05          # blocks until two consecutive J agree within 5 %
      hold_max: 10                  # at most 10 blocks per hold
      probe_step: 0.5               # first probe delta_hat0 + 0.5
      step_limit: 2.0               # largest jump of delta_hat per hold
