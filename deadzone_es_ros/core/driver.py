"""The plant-driver protocol: what the plant loop needs from a robot (or from its model).

ROS-free. The loop (:mod:`.plant_loop`) calls :meth:`PlantDriver.step` once per period with
u(k), already decided by its safety layer (watchdog, saturation, tilt stop, stall policy), and
publishes the sample it gets back: /measurement = y(k) in the design model's output order plus
the applied input last, and /theta = θ(k). A link failure for one step is a
:class:`DriverError`: the loop counts it and publishes nothing for that step.

A driver is loaded from the plant parameter ``plant.driver``: "simulated" (the WHEEL model behind
the true dead-zone, Fig 2.5), or "path/to/file.py:factory" / "package.module:factory", where
``factory(config: ExperimentConfig, options: dict) -> PlantDriver`` and the options come from
``plant.driver_options`` ("key=value,key=value").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable


@dataclass(frozen=True)
class DriverSample:
    """One step k as the robot reports it."""

    y: tuple[float, ...]        # outputs y(k), in the design model's output order (output_names)
    theta: float                # body angle θ(k) [rad] as the robot knows it
    u_applied: float | None     # the input the actuator applied in step k, if the hardware knows
                                # it (the simulator does: D_δ(u)); None when it does not


@runtime_checkable
class PlantDriver(Protocol):
    output_names: tuple[str, ...]   # names of y, design-model order (JointState.name of /measurement)

    def step(self, u: float) -> DriverSample:
        """Apply u(k) — already decided by the loop's safety layer (watchdog, saturation) — and
        return the sample of step k (y(k), θ(k), applied input). Called once per period."""
        ...

    def close(self) -> None:
        ...


class DriverError(Exception):
    """The link failed for this step (timeout, garbled frame): the loop counts it, publishes
    nothing for that step, and its watchdog/tilt logic stays in charge."""


__all__ = ["DriverSample", "PlantDriver", "DriverError"]
