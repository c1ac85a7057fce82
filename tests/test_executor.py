"""LeanExecutor: a subscription its node takes itself (the real-time plant's /u) is never
waited on or taken by the executor; every other one is, in arrival order."""

import os

import pytest

from tests.paths import wait_for

pytestmark = pytest.mark.graph        # it joins DDS (its own context, the run's domain)


@pytest.fixture
def node_and_executor():
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from deadzone_es_ros.ros.executor import LeanExecutor

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(os.environ["ROS_DOMAIN_ID"]),
               signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("executor_test", context=context, start_parameter_services=False)
    executor = LeanExecutor(context=context)
    executor.add_node(node)
    yield node, executor
    executor.shutdown(timeout_sec=1.0)
    node.destroy_node()
    rclpy.try_shutdown(context=context)


def test_a_subscription_taken_by_its_owner_is_left_to_it(node_and_executor):
    from std_msgs.msg import Float64

    from deadzone_es_ros.ros.qos import topic_qos

    node, executor = node_and_executor
    by_executor, by_owner = [], []
    pub_a = node.create_publisher(Float64, "/executor_test_a", topic_qos("/u"))
    pub_b = node.create_publisher(Float64, "/executor_test_b", topic_qos("/u"))
    node.create_subscription(Float64, "/executor_test_a", lambda m: by_executor.append(m.data), topic_qos("/u"))
    owned = node.create_subscription(Float64, "/executor_test_b", lambda m: by_owner.append(m.data),
                                     topic_qos("/u"))
    owned.taken_by_owner = True
    wait_for(lambda: pub_a.get_subscription_count() and pub_b.get_subscription_count(), what="matched")
    for value in (1.0, 2.0, 3.0):
        pub_a.publish(Float64(data=value))
        pub_b.publish(Float64(data=value))

    def spun():
        executor.spin_once(timeout_sec=0.05)
        return len(by_executor) == 3
    wait_for(spun, what="the executor taking the three samples it owns")
    assert by_executor == [1.0, 2.0, 3.0]
    assert by_owner == []                          # never taken by the executor
    taken = []

    def take():                                    # the owner takes them, oldest first
        with owned.handle:
            sample = owned.handle.take_message(owned.msg_type, owned.raw)
        if sample is not None:
            taken.append(sample[0].data)
        return len(taken) == 3
    wait_for(take, what="the owner taking its three samples", poll=0.01)
    assert taken == [1.0, 2.0, 3.0] and by_owner == []
