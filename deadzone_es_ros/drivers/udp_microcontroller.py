"""Example robot driver: a microcontroller on a UDP link (copy this file for your robot).

Load it with ``-p plant.driver:=deadzone_es_ros.drivers.udp_microcontroller:make_driver
-p plant.driver_options:="host=192.168.1.50,port=9870,timeout=0.004"``. Each period the loop
calls :meth:`step`: one command frame goes out, the firmware applies u, samples its sensors and
answers with one sensor frame carrying the same sequence number. All fields little-endian:

    command  "DZU1" | seq u32 | u f64 [A]                                    | crc32 u32   20 bytes
    sensor   "DZY1" | seq u32 | flags u8 | n u8 | 0 u16 | theta f64 [rad]
             | u_applied f64 [A] | y[0..n-1] f64 (design-model order)       | crc32 u32   32 + 8 n bytes

crc32 is zlib's CRC-32 of every byte before it; flags bit 0: u_applied was measured (else the
loop reports the command it sent). A frame with a bad magic, length, count or checksum is dropped;
a sensor frame of an earlier sequence number (a late answer) is dropped; no answer to this step's
command within ``timeout`` is a :class:`DriverError` for this step. The firmware runs its own
watchdog (no valid command for a while: motor off), independent of the loop's.
"""

from __future__ import annotations

import socket
import struct
import time
import zlib

from ..core.driver import DriverError, DriverSample
from ..core.errors import ConfigError
from ..core.loop import design_model

COMMAND_MAGIC, SENSOR_MAGIC = b"DZU1", b"DZY1"
COMMAND = struct.Struct("<4sId")             # + crc32
SENSOR_HEAD = struct.Struct("<4sIBBHdd")     # + n f64 + crc32
CRC = struct.Struct("<I")
U_APPLIED_MEASURED = 0x01


def with_crc(body: bytes) -> bytes:
    return body + CRC.pack(zlib.crc32(body))


def checked(frame: bytes) -> bytes | None:
    """The frame's body if its CRC-32 matches, else None."""
    if len(frame) < CRC.size or CRC.unpack_from(frame, len(frame) - CRC.size)[0] != zlib.crc32(frame[:-CRC.size]):
        return None
    return frame[:-CRC.size]


class UdpMicrocontrollerDriver:
    """A :class:`~deadzone_es_ros.core.driver.PlantDriver` over UDP (one datagram per frame)."""

    def __init__(self, output_names: tuple[str, ...], host: str, port: int, timeout_s: float):
        self.output_names = tuple(output_names)
        self.timeout_s = timeout_s
        self.seq = 0
        self.dropped = {"garbled": 0, "stale": 0}       # frames dropped, by reason
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.connect((host, port))                  # only the microcontroller's datagrams come in

    def step(self, u: float) -> DriverSample:
        self.seq = (self.seq + 1) & 0xFFFFFFFF
        try:                                             # (OSError: e.g. ICMP port unreachable)
            self.sock.send(with_crc(COMMAND.pack(COMMAND_MAGIC, self.seq, float(u))))
        except OSError as exc:
            raise DriverError(f"command {self.seq} not sent: {exc}") from None
        deadline = time.monotonic() + self.timeout_s
        while (remaining := deadline - time.monotonic()) > 0:
            self.sock.settimeout(remaining)
            try:
                frame = self.sock.recv(2048)
            except socket.timeout:
                break
            except OSError:                              # the microcontroller's port is closed: no answer
                continue
            body = checked(frame)
            n = len(self.output_names)
            if body is None or len(body) != SENSOR_HEAD.size + 8 * n or body[:4] != SENSOR_MAGIC:
                self.dropped["garbled"] += 1
                continue
            _, seq, flags, count, _, theta, u_applied = SENSOR_HEAD.unpack_from(body)
            if count != n or seq != self.seq:            # seq: the late answer to an earlier command
                self.dropped["garbled" if count != n else "stale"] += 1
                continue
            y = struct.unpack_from(f"<{n}d", body, SENSOR_HEAD.size)
            return DriverSample(y, theta, u_applied if flags & U_APPLIED_MEASURED else None)
        raise DriverError(f"no valid sensor frame for command {self.seq} within {self.timeout_s * 1e3:g} ms")

    def close(self) -> None:
        self.sock.close()


def make_driver(config, options: dict) -> UdpMicrocontrollerDriver:
    """``plant.driver`` factory; options: host (127.0.0.1), port (9870), timeout [s] (Ts / 2)."""
    unknown = set(options) - {"host", "port", "timeout"}
    if unknown:
        raise ConfigError(f"parameter 'plant.driver_options': unknown option(s) {', '.join(sorted(unknown))} "
                          "(udp_microcontroller takes host, port, timeout)")
    try:
        port, timeout = int(options.get("port", 9870)), float(options.get("timeout", config.sample_time / 2))
    except ValueError as exc:
        raise ConfigError(f"parameter 'plant.driver_options': {exc}") from None
    if not 0 < port < 65536 or not 0 < timeout < 10:
        raise ConfigError("parameter 'plant.driver_options': port must lie in 1..65535, timeout in (0, 10) s")
    return UdpMicrocontrollerDriver(design_model(config).output_names, options.get("host", "127.0.0.1"), port, timeout)
