"""The ROS 2 adapters: the node processes over the core's step objects, their executor,
parameters, QoS and life cycle, and the launch-free orchestration of the graph."""
