# deadzone_es_ros — the nonlinear digital twin of a small geared DC balancing robot (issue 19,
# docs/twin.md). Load it over physical.yaml:
#   deadzone-es simulate --config config/physical.yaml --config config/twin.yaml
#   ros2 run deadzone_es_ros plant --ros-args --params-file config/physical.yaml --params-file config/twin.yaml
# The body and the drive are Table 4.1's (the e-nuvo WHEEL, catalog values); what this file adds is
# the real robot's actuator and sensors. Where each value comes from is said beside it: a datasheet
# class, or "assumed" (no measurement of the WHEEL backs it).
/**:
  ros__parameters:
    plant:
      model: nonlinear              # A.1-A.2 integrated by RK4 (core/twin.py)
      substeps: 4                   # RK4 steps per Ts = 10 ms: h = 2.5 ms, h|lambda| < 0.03 for the body's 10.2 1/s
      # Dead-zone: 20 % asymmetry around the thesis's delta = 2 A (assumed: brush preload and the
      # H-bridge's dead time differ per direction; the issue's 10-20 %)
      dead_zone_positive: 2.2       # [A], u > 0
      dead_zone_negative: 1.8       # [A], u < 0
      # Wheel friction (assumed): Coulomb 20 % of the dead-zone's torque eta i K_t delta = 0.126 N m,
      # gearbox-class; viscous doubled over Table 4.1's c = 1e-4 N m s
      coulomb_friction: 0.025       # [N m]
      friction_velocity: 0.25       # [rad/s] tanh regularisation (RK4 stability: h slope gain = 0.9 < 2)
      viscous_friction: 1.0e-4      # [N m s], added to physical.c
      input_delay: 1                # [samples] assumed: the command reaches the PWM one period late (serial link)
      encoder_counts: 1024          # per revolution of phi (assumed: 256-line quadrature encoder, x4 decoding)
      # Gyro: MEMS class (InvenSense MPU-6050 datasheet: rate noise density 0.005 deg/s/sqrt(Hz))
      gyro_noise_density: 8.7e-5    # [rad/s/sqrt(Hz)] = 0.005 deg/s/sqrt(Hz)
      gyro_bias: 0.0087             # [rad/s] = 0.5 deg/s residual after a start-up calibration (assumed;
                                    # the datasheet's uncalibrated zero-rate offset is +-20 deg/s)
      gyro_bias_walk: 4.0e-5        # [rad/s^2/sqrt(Hz)] assumed: consumer-MEMS Allan-variance class (1e-5 .. 1e-4)
      theta_source: complementary   # the firmware's tilt: complementary filter of gyro and accelerometer
      complementary_alpha: 0.98     # assumed: the common firmware choice (time constant 0.49 s at 100 Hz)
      accel_noise_std: 0.003        # [rad] MPU-6050 class: 400 ug/sqrt(Hz) x sqrt(50 Hz) = 2.8e-3 g per sample
    controller:
      design_model: physical        # the thesis's LQG on the linear physical model (§4.3)
