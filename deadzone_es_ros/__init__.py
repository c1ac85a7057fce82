"""deadzone_es_ros: discrete-time extremum seeking for dead-zone compensation (Novita thesis).

Layers (README, "Design"): :mod:`.core` (pure numpy/scipy/python-control: parameter and topic
tables, models, LQG, extremum seeker, offline simulator), :mod:`.io` (ROS-free files: parameter
files, rosbag2/MCAP bags, plots), :mod:`.ros` (the rclpy nodes, executor, orchestration),
:mod:`.cli` (the ``deadzone-es`` verbs) and :mod:`.benchmarks`.
"""

__version__ = "0.1.0"
