# Overlay for a closed-loop identification experiment (CL-MOESP, Appendix B): the extremum
# seeker stays off (delta_hat keeps its initial value), the controller adds a PRBS excitation r1
# to its command (before the dead-zone inverse) and publishes it on /excitation. Load after the
# experiment's file:
#   deadzone-es simulate --config config/physical.yaml --config config/identify.yaml --out DIR
#   deadzone-es run      --config config/physical.yaml --config config/identify.yaml --record BAG
# then: deadzone-es identify BAG --out model.yaml   (or DIR for the offline run)
/**:
  ros__parameters:
    extremum_seeker:
      start_time: -1.0              # ES off: no dither on delta, delta_hat fixed
    excitation:
      kind: prbs                    # none | prbs | multisine
      amplitude: 3.0                # +-3 A: larger than the dead-zone (2 A) so it reaches the plant
      clock_period: 1               # samples per PRBS level (white up to Nyquist)
      seed: 1
      start_time: 0.0
    simulation:
      t_end: 300.0                  # 30 000 samples: ~70 % to identify, ~30 % to validate
