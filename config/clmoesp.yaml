# Overlay for the CL-MOESP identified model (§4.5). Load after physical.yaml, or alone:
#   deadzone-es simulate --config config/physical.yaml --config config/clmoesp.yaml
#   deadzone-es simulate --model clmoesp                      (the same experiment)
#   ros2 run deadzone_es_ros plant --ros-args --params-file config/physical.yaml --params-file config/clmoesp.yaml
# The model brings its own presets (core/models.py, applied to every parameter not set here or
# on the command line): tilt_limit 10.0 (the identified states are not in radians; the start-up
# transient of x5 reaches ~1.4) and extremum_seeker.gain 1.0 (K = 3, the thesis's value, does
# not settle on this model; K = 1 converges, README table). `deadzone-es params --config
# config/clmoesp.yaml` prints them.
/**:
  ros__parameters:
    plant:
      model: clmoesp
