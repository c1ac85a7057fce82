# deadzone_es_ros — the thesis experiment on the physical-equation model (Novita, "Extremum
# Seeking for Dead-Zone Compensation", Kanazawa Univ., §4.4).
#
# ROS 2 parameter file: nodes load it with `--ros-args --params-file config/physical.yaml`;
# the offline tools with `deadzone-es simulate --config config/physical.yaml`. `/**` applies
# to every node; each node declares only the keys it uses.
#
# Every parameter has the thesis's value as its default in the parameter table
# (deadzone_es_ros/core/parameters.py): Table 4.1, the CL-MOESP matrices, the LQG weights
# (Q = I, R = 1, W = 1, V = 0.01² I), the ES settings (a = 1/16, L = 1800, N = 180, φ = 100,
# K = 3, ES on at 200 s), Ts = 0.01 s, true δ = 2. This file therefore only names the
# experiment; `deadzone-es params` prints every parameter with its default and description,
# as a parameter file to start your own robot's from (`deadzone-es params > my_robot.yaml`).
# YAML 1.1 is used by rcl: quote strings such as 'y', 'on', 'no'.
/**:
  ros__parameters:
    plant:
      model: physical               # physical | clmoesp
    simulation:
      t_end: 1000.0                 # [s], Fig 4.5
