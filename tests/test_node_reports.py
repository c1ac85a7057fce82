"""What a node reports at exit: the publications it made (not the steps it began), and the
seeker's /theta jitter.

A stop (SIGINT shuts the context down) can land between two publications of one step; the
publish that follows raises. ``bench graph`` compares each node's ``published`` counts with the
bag, so a count taken from the step index reported a message as lost that was never sent
(seen in a real-time run: /theta 2898 recorded of "2899"). The nodes run in this process, one
publisher made to fail as a publish after the context went down does.
"""

import os

import pytest

from tests.paths import PHYSICAL


class ContextWentDown(RuntimeError):
    """What rclpy raises from publish() once the context is shut down (an RCLError)."""


class FailingPublisher:
    """Stands in for one of a node's publishers: every publish fails."""

    def __init__(self, real):
        self.topic_name = real.topic_name

    def publish(self, msg):
        raise ContextWentDown("publisher's context is invalid")


@pytest.fixture
def node_of():
    """``node_of(NodeClass, **kwargs)``: the node on this process's default context
    (config/physical.yaml), lockstep, destroyed at teardown."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=["--ros-args", "--params-file", str(PHYSICAL)], domain_id=int(os.environ["ROS_DOMAIN_ID"]),
               signal_handler_options=SignalHandlerOptions.NO)
    made = []

    def make(node_class, **kwargs):
        made.append(node_class(**kwargs))
        return made[-1]

    yield make
    for node in made:
        node.destroy_node()
    rclpy.try_shutdown()


def test_the_plant_counts_theta_but_not_the_measurement_that_failed(node_of):
    from deadzone_es_ros.ros.nodes.plant import PlantNode

    plant = node_of(PlantNode)
    plant.running = True
    plant.step(0.0)                                   # θ(0) and measurement(0) go out
    plant.pub_measurement = FailingPublisher(plant.pub_measurement)
    with pytest.raises(ContextWentDown):
        plant.step(0.0)                               # θ(1) goes out, measurement(1) does not
    assert plant.report()["published"] == {"/theta": 2, "/measurement": 1}


def test_the_controller_counts_u_but_not_the_excitation_that_failed(node_of):
    import numpy as np

    from deadzone_es_ros.ros.nodes.controller import ControllerNode

    controller = node_of(ControllerNode)
    controller.publish_u(np.zeros(1))
    controller.pub_excitation = FailingPublisher(controller.pub_excitation)
    with pytest.raises(ContextWentDown):
        controller.publish_u(np.zeros(1))
    assert controller.report()["published"] == {"/u": 2, "/excitation": 1}


def test_the_seeker_counts_each_output_up_to_the_one_that_failed(node_of):
    from std_msgs.msg import Float64

    from deadzone_es_ros.core.topology import published_by
    from deadzone_es_ros.ros.nodes.extremum_seeker import ExtremumSeekerNode

    seeker = node_of(ExtremumSeekerNode)
    seeker.ready = True
    outputs = [topic.name for topic in published_by("extremum_seeker")]     # δ first, as published
    seeker.on_theta(Float64(data=0.01), {})
    failing = published_by("extremum_seeker")[2]
    seeker.outputs[failing.series] = FailingPublisher(seeker.outputs[failing.series])
    with pytest.raises(ContextWentDown):
        seeker.on_theta(Float64(data=0.01), {})
    assert seeker.report()["published"] == {
        name: 2 if i < 2 else 1 for i, name in enumerate(outputs)}


def test_a_composed_recorder_keeps_only_what_the_publisher_sent(node_of, tmp_path):
    """Intra-process comms: the bag and a composed subscriber get a message once DDS has taken it,
    so a publish that raises is missing from the bag as from the publisher's count."""
    from deadzone_es_ros.io.bag import BagReader
    from deadzone_es_ros.ros.intra_process import IntraProcessBus
    from deadzone_es_ros.ros.nodes.plant import PlantNode
    from deadzone_es_ros.ros.nodes.recorder import Recorder

    bus = IntraProcessBus(("plant", "controller", "extremum_seeker"))
    plant = node_of(PlantNode, intra_process=bus)
    recorder = node_of(Recorder, intra_process=bus, bag_path=str(tmp_path / "bag"), sim_time=True)
    plant.running = True
    plant.publish_clock(0)
    plant.step(0.0)
    plant.pub_theta._dds = FailingPublisher(plant.pub_theta._dds)     # the DDS write under it fails
    with pytest.raises(ContextWentDown):
        plant.step(0.0)
    recorder.close()
    recorded = {name: info.count for name, info in BagReader(tmp_path / "bag").topics().items()}
    assert plant.report()["published"] == {"/theta": 1, "/measurement": 1}
    assert recorded["/theta"] == 1 and recorded["/measurement"] == 1


def test_the_seekers_theta_jitter_leaves_out_plant_stalls_and_lost_samples(node_of):
    """Real time: the seeker's /theta period jitter (its report's ``theta_receive_jitter_us``) is
    |Δreception − Ts| between consecutive samples sent one period apart, as at the plant's side."""
    from deadzone_es_ros.ros.nodes.extremum_seeker import ExtremumSeekerNode

    seeker = node_of(ExtremumSeekerNode)
    ms = 1_000_000
    for sequence, sent_ms, received_ms in ((1, 0, 0.1), (2, 10, 10.3),   # 0.2 ms late: counts
                                           (3, 40, 40.1),                # the plant skipped 2 periods
                                           (4, 50, 50.5),                # 0.4 ms: counts
                                           (6, 60, 60.1)):               # θ(5) lost on the way
        seeker._theta_received({"publication_sequence_number": sequence, "source_timestamp": 1_000 * ms + sent_ms * ms,
                                "received_timestamp": 1_000 * ms + round(received_ms * ms)})
    jitter = seeker.report()["theta_receive_jitter_us"]
    assert jitter["n"] == 2 and jitter["max"] == 400.0
