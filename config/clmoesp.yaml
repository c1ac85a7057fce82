# Overlay for the CL-MOESP identified model (§4.5). Load after physical.yaml, or alone:
#   deadzone-es simulate --config config/physical.yaml --config config/clmoesp.yaml
#   ros2 run deadzone_es_ros plant --ros-args --params-file config/physical.yaml --params-file config/clmoesp.yaml
# K = 3 (the thesis's value) does not settle on this model; K = 1 converges (README table).
/**:
  ros__parameters:
    plant:
      model: clmoesp
    tilt_limit: 10.0                # identified states are not in radians; the start-up transient of x5 reaches ~1.4
    extremum_seeker:
      gain: 1.0
