"""Small real-time plant drivers for ``check-driver``'s tests, each breaking one part of the contract.

The WHEEL model (core.loop.build_plant) stepped by a thread at absolute deadlines once /u has a publisher,
publishing /measurement (JointState) and /theta, subscribing /u, with a 0.1 s watchdog (no u:
u = 0), exactly one thing wrong:

    python -m tests.broken_plants --fault layout        # /measurement without u_applied
    python -m tests.broken_plants --fault rate          # steps every 2 Ts: 50 Hz for Ts = 0.01 s
    python -m tests.broken_plants --fault no-watchdog   # keeps applying the last u forever
    python -m tests.broken_plants --fault none          # nothing wrong (the tests' control)

``--udp-port P`` steps the example UDP driver (deadzone_es_ros/drivers/udp_microcontroller.py)
instead, talking to tests/fake_microcontroller.py on 127.0.0.1:P: a step whose link failed
(DriverError) publishes nothing, as the plant loop does.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time

import numpy as np

from deadzone_es_ros.core.driver import DriverError, DriverSample

FAULTS = ("none", "layout", "rate", "no-watchdog")
COMMAND_TIMEOUT_S = 0.1


class _Wheel:
    """The WHEEL model (core.plant.WheelPlant) as a PlantDriver."""

    def __init__(self, plant):
        self.plant = plant
        self.output_names = tuple(plant.model.output_names)

    def step(self, u: float) -> DriverSample:
        applied, y, theta = self.plant.step(np.array([u]))
        return DriverSample(tuple(float(v) for v in y[0]), float(theta[0]), float(applied[0]))

    def close(self) -> None:
        pass


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fault", choices=FAULTS, required=True)
    parser.add_argument("--config", action="append", default=[])
    parser.add_argument("--udp-port", type=int, help="step the example UDP driver on 127.0.0.1:PORT")
    args = parser.parse_args(argv)

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from deadzone_es_ros.core.loop import build_plant
    from deadzone_es_ros.io.parameter_files import load_config
    from deadzone_es_ros.ros.executor import make_executor
    from deadzone_es_ros.ros.qos import command_reader_qos, topic_qos

    config = load_config(args.config)
    if args.udp_port:
        from deadzone_es_ros.drivers.udp_microcontroller import make_driver

        driver = make_driver(config, {"port": str(args.udp_port)})
    else:
        driver = _Wheel(build_plant(config))
    names = list(driver.output_names) + ([] if args.fault == "layout" else ["u_applied"])
    rclpy.init()
    node = rclpy.create_node(f"broken_plant_{args.fault.replace('-', '_')}")
    pub_meas = node.create_publisher(JointState, "measurement", topic_qos("/measurement"))
    pub_theta = node.create_publisher(Float64, "theta", topic_qos("/theta"))
    state = {"u": 0.0, "at": None}

    def on_u(msg):
        state["u"], state["at"] = msg.data, time.monotonic()

    sub_u = node.create_subscription(Float64, "u", on_u, command_reader_qos("/u", "realtime"))

    def tick():
        if sub_u.get_publisher_count() == 0 and state["at"] is None:
            return                                   # no commander yet: the robot waits, upright
        silent = state["at"] is None or time.monotonic() - state["at"] > COMMAND_TIMEOUT_S
        u = 0.0 if silent and args.fault != "no-watchdog" else state["u"]
        try:
            sample = driver.step(u)
        except DriverError:
            return                                   # the link failed for this step: nothing to publish
        applied = u if sample.u_applied is None else sample.u_applied
        msg = JointState()
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.name = names
        msg.position = list(sample.y) + ([] if args.fault == "layout" else [applied])
        pub_meas.publish(msg)
        pub_theta.publish(Float64(data=sample.theta))

    period = config.sample_time * (2 if args.fault == "rate" else 1)

    def loop():
        deadline = time.monotonic()
        while rclpy.ok():
            deadline += period
            now = time.monotonic()
            if now - deadline > period:              # a stall: on to now, never replayed
                deadline = now
            time.sleep(max(0.0, deadline - now))
            try:
                tick()
            except Exception:  # noqa: BLE001 - the context went down under a publish (SIGINT)
                return

    threading.Thread(target=loop, daemon=True).start()
    sys.setswitchinterval(1e-4)          # as the nodes' realtime.switch_interval: the loop thread is not kept waiting
    executor = make_executor(node.context)
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
