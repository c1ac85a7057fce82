"""A fake microcontroller for the example UDP driver (deadzone_es_ros/drivers/udp_microcontroller.py).

It runs the WHEEL model (core.plant.WheelPlant via core.loop.build_plant: x(k+1) = A x + B D_δ(u),
Fig 2.5) on the far end of a loopback UDP socket and speaks the driver's frame format: each valid
command frame is one plant step (the host's command triggers the sampling, as in many robot
firmwares) answered by one sensor frame with the same sequence number. Its firmware watchdog: no
valid command for ``--watchdog`` seconds and it steps the robot on its own every Ts with the motor
off (u = 0), so the physics goes on while the host is away, until commands return.

    python -m tests.fake_microcontroller --config config/physical.yaml [--port 0] [--watchdog 0.1]

prints ``port N`` on stdout once it listens, then reads fault commands on stdin, one a line:
``dead N`` (the next N commands are lost: not applied, no answer), ``garble`` (the next answer
has a byte flipped), ``late S`` (the next answer is sent S seconds late) — each answered ``ok``
once armed —, ``status`` (one JSON
line: steps, theta_max, fell, watchdog_trips, motor_off_steps, lost_commands, bad_commands).
Loopback only (127.0.0.1). Exits on EOF of stdin.
"""

from __future__ import annotations

import argparse
import json
import math
import socket
import sys
import threading
import time

import numpy as np

from deadzone_es_ros.core.config import build_config
from deadzone_es_ros.core.loop import build_plant
from deadzone_es_ros.drivers.udp_microcontroller import (COMMAND, COMMAND_MAGIC, SENSOR_HEAD, SENSOR_MAGIC,
                                                         U_APPLIED_MEASURED, checked, with_crc)
from deadzone_es_ros.io.parameter_files import load_parameter_files


class FakeMicrocontroller:
    def __init__(self, config, port: int = 0, watchdog_s: float = 0.1):
        self.plant = build_plant(config)
        self.sample_time = config.sample_time
        self.tilt_limit = config.plant.tilt_limit
        self.watchdog_s = watchdog_s
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.port = self.sock.getsockname()[1]
        self.lock = threading.Lock()
        self.faults = {"dead": 0, "garble": 0, "late": []}
        self.status = {"steps": 0, "theta_max": 0.0, "fell": False, "watchdog_trips": 0, "motor_off_steps": 0,
                       "lost_commands": 0, "bad_commands": 0}
        self.last_command_s: float | None = None
        self.motor_off = False

    def _step(self, u: float):
        """One plant step with u (under the lock); returns (u_applied, y, θ) of the step."""
        applied, y, theta = self.plant.step(np.array([u]))
        th = float(theta[0])
        st = self.status
        st["steps"] += 1
        if math.isfinite(th):
            st["theta_max"] = max(st["theta_max"], abs(th))
        st["fell"] = st["fell"] or not (math.isfinite(th) and abs(th) <= self.tilt_limit)
        return float(applied[0]), [float(v) for v in y[0]], th

    def serve(self) -> None:
        """Receive commands, step, answer (the main loop of the firmware)."""
        while True:
            frame, address = self.sock.recvfrom(2048)
            body = checked(frame)
            if body is None or len(body) != COMMAND.size or body[:4] != COMMAND_MAGIC:
                self.status["bad_commands"] += 1
                continue
            _, seq, u = COMMAND.unpack(body)
            with self.lock:
                if self.faults["dead"] > 0:
                    self.faults["dead"] -= 1
                    self.status["lost_commands"] += 1
                    continue
                if not math.isfinite(u):
                    self.status["bad_commands"] += 1
                    continue
                self.last_command_s = time.monotonic()
                self.motor_off = False
                u_applied, y, theta = self._step(u)
                garble = self.faults["garble"] > 0
                self.faults["garble"] -= garble
                delay = self.faults["late"].pop(0) if self.faults["late"] else 0.0
            head = SENSOR_HEAD.pack(SENSOR_MAGIC, seq, U_APPLIED_MEASURED, len(y), 0, theta, u_applied)
            reply = bytearray(with_crc(head + np.asarray(y, dtype="<f8").tobytes()))
            if garble:
                reply[len(reply) // 2] ^= 0xFF
            if delay:
                threading.Timer(delay, self.sock.sendto, (bytes(reply), address)).start()
            else:
                self.sock.sendto(bytes(reply), address)

    def watchdog(self) -> None:
        """Firmware watchdog: without a command for watchdog_s, the robot goes on with the motor off."""
        next_s = time.monotonic()
        while True:
            next_s += self.sample_time
            time.sleep(max(0.0, next_s - time.monotonic()))
            with self.lock:
                last = self.last_command_s
                if last is None or time.monotonic() - last <= self.watchdog_s:
                    continue
                if not self.motor_off:
                    self.motor_off = True
                    self.status["watchdog_trips"] += 1
                self._step(0.0)
                self.status["motor_off_steps"] += 1

    def control(self, line: str) -> None:
        words = line.split()
        if not words:
            return
        with self.lock:
            if words[0] == "dead":
                self.faults["dead"] += int(words[1])
            elif words[0] == "garble":
                self.faults["garble"] += 1
            elif words[0] == "late":
                self.faults["late"].append(float(words[1]))
            elif words[0] == "status":
                print(json.dumps(self.status), flush=True)
                return
            else:
                return
            print("ok", flush=True)        # the fault is armed: the host's next command meets it


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", action="append", default=[])
    parser.add_argument("--port", type=int, default=0)
    parser.add_argument("--watchdog", type=float, default=0.1, help="firmware watchdog [s]")
    parser.add_argument("-p", dest="overrides", action="append", default=[], metavar="NAME=VALUE")
    args = parser.parse_args(argv)
    params = load_parameter_files(args.config)
    for item in args.overrides:
        name, _, value = item.partition("=")
        params[name] = json.loads(value)
    mcu = FakeMicrocontroller(build_config(params), args.port, args.watchdog)
    threading.Thread(target=mcu.serve, daemon=True).start()
    threading.Thread(target=mcu.watchdog, daemon=True).start()
    print(f"port {mcu.port}", flush=True)
    for line in sys.stdin:
        mcu.control(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
