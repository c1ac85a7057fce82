"""The plant-driver protocol: what the plant loop (:mod:`.plant_loop`) needs from a robot.

A driver applies the input the loop's safety layer decided and returns the sample of that
step; it knows nothing of ROS, of the watchdog, of saturation or of the tilt stop (the loop
keeps them, :class:`~.plant_loop.PlantLoop`). ROS-free: no rclpy here.

* :class:`SimulatedDriver` — the WHEEL model behind the true dead-zone D_δ (Fig 2.5), the
  default (``plant.driver: simulated``): the numbers of the offline simulator, bit for bit.
* :func:`load_driver` — any other value of ``plant.driver`` is ``path/to/file.py:factory`` or
  ``package.module:factory``; ``factory(config, options) -> PlantDriver`` with ``options`` the
  ``key=value,key=value`` string ``plant.driver_options`` as a dict of strings. A load failure
  is a :class:`~.errors.ConfigError` of one line (the node exits 2 with it).
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .config import ExperimentConfig
from .dead_zone import dead_zone
from .errors import ConfigError
from .loop import build_plant

#: The value of ``plant.driver`` that selects :class:`SimulatedDriver`.
SIMULATED = "simulated"


@dataclass(frozen=True)
class DriverSample:
    """One step's sample as the robot knows it."""

    y: tuple[float, ...]        # outputs y(k), in the design model's output order (output_names)
    theta: float                # body angle θ(k) [rad] as the robot knows it
    u_applied: float | None     # the input the actuator applied in step k, if the hardware knows
    #                             it (the simulator does: D_δ(u)); None when it does not


@runtime_checkable
class PlantDriver(Protocol):
    """A robot (or a model of one) on the plant loop's clock."""

    output_names: tuple[str, ...]   # names of y, design-model order (JointState.name of /measurement)

    def step(self, u: float) -> DriverSample:
        """Apply u(k) — already decided by the loop's safety layer (watchdog, saturation) — and
        return the sample of step k (y(k), θ(k), applied input). Called once per period."""

    def close(self) -> None: ...


class DriverError(Exception):
    """The link failed for this step (timeout, garbled frame): the loop counts it, publishes
    nothing for that step, and its watchdog and tilt logic stay in charge."""


class SimulatedDriver:
    """The WHEEL model x(k+1) = A x + B D_δ(u), y = C x + D D_δ(u) (Fig 2.5) as a driver.

    :meth:`step` is :meth:`.WheelPlant.step` on one row: the lockstep graph and the offline
    simulator step the same object the same way, so their numbers agree bit for bit.

    Real time may call :meth:`prepare` after a step's publication: when y(k), θ(k) and D_δ(u(k))
    can be had before u(k) without changing a value (no feedthrough, no noise; the thesis
    models), it advances the state and computes the next sample's y and θ then, so that the
    step at the next deadline only computes D_δ(u) (what it returns is bit for bit what
    :meth:`.WheelPlant.step` would: ``tests/test_realtime_schedule.py``)."""

    def __init__(self, config: ExperimentConfig, options: dict | None = None):
        if options:
            raise ConfigError(f"parameter 'plant.driver_options': the simulated driver takes no options "
                              f"(got '{sorted(options)[0]}')")
        self.plant = plant = build_plant(config)
        self.output_names = tuple(plant.model.output_names)
        self.can_prepare = (not plant.model.has_feedthrough and not plant.measurement_noise_std
                            and not plant.process_noise_std)
        self._u = np.zeros(1)
        self._pending = False       # a prepared step's state advance is still to do
        self._ready: tuple[tuple[float, ...], float] | None = None

    def step(self, u: float) -> DriverSample:
        plant = self.plant
        u_arr = self._u
        if self._ready is not None:      # y(k), θ(k) are ready: only D_δ(u(k)) is computed here
            y, theta = self._ready
            self._ready = None
            u_arr[0] = u
            limit = plant.actuator_limit
            applied = float(dead_zone(np.minimum(np.maximum(u_arr, -limit), limit), plant.true_dead_zone)[0])
            self._pending = True
            return DriverSample(y, theta, applied)
        self._advance()
        applied, y_arr, theta = plant.step(np.array([u]))
        return DriverSample(tuple(y_arr[0].tolist()), float(theta[0]), float(applied[0]))

    def _advance(self) -> None:
        if self._pending:
            self._pending = False
            self.plant.step(self._u)     # x(k+1) of the step whose outputs went out already

    def prepare(self) -> None:
        """Between two steps (real time): advance the state of the step just published and, where
        the outputs do not depend on the next u, compute them now (see the class docstring)."""
        self._advance()
        if self.can_prepare:
            plant = self.plant
            self._ready = (tuple(plant.measure()[0].tolist()), float(plant.theta[0]))

    def close(self) -> None:
        pass


def parse_options(text: str) -> dict[str, str]:
    """``plant.driver_options`` ("key=value,key=value") as a dict; a malformed item is a ConfigError."""
    options: dict[str, str] = {}
    for item in (part.strip() for part in (text or "").split(",")):
        if not item:
            continue
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(f"parameter 'plant.driver_options': '{item}' is not key=value")
        if key in options:
            raise ConfigError(f"parameter 'plant.driver_options': '{key}' is given twice")
        options[key] = value.strip()
    return options


def _factory(spec: str):
    """The factory named by ``file.py:factory`` or ``package.module:factory``."""
    where, sep, name = spec.rpartition(":")
    if not sep or not where or not name.isidentifier():
        raise ConfigError(f"parameter 'plant.driver': '{spec}' is neither 'simulated' nor "
                          "'path/to/file.py:factory' nor 'package.module:factory'")
    try:
        if where.endswith(".py"):
            path = os.path.abspath(os.path.expanduser(where))
            if not os.path.isfile(path):
                raise ConfigError(f"parameter 'plant.driver': no such file '{where}'")
            module_name = f"deadzone_es_driver_{abs(hash(path))}"
            module_spec = importlib.util.spec_from_file_location(module_name, path)
            if module_spec is None or module_spec.loader is None:
                raise ConfigError(f"parameter 'plant.driver': '{where}' cannot be loaded as Python")
            module = importlib.util.module_from_spec(module_spec)
            sys.modules[module_name] = module
            module_spec.loader.exec_module(module)
        else:
            module = importlib.import_module(where)
    except ConfigError:
        raise
    except Exception as exc:  # noqa: BLE001 - anything the driver's module raises: one line
        raise ConfigError(f"parameter 'plant.driver': importing '{where}' failed: {type(exc).__name__}: "
                          f"{' '.join(str(exc).split())}") from None
    factory = getattr(module, name, None)
    if not callable(factory):
        raise ConfigError(f"parameter 'plant.driver': '{where}' has no callable '{name}'")
    return factory


def check_driver(driver, where: str, outputs: int | None = None) -> None:
    """What the loop needs of a driver object (``output_names``, ``step``, ``close``); ``outputs``:
    how many outputs the design model has (the controller reads that many)."""
    for method in ("step", "close"):
        if not callable(getattr(driver, method, None)):
            raise ConfigError(f"parameter 'plant.driver': '{where}' returned {type(driver).__name__}, "
                              f"which has no {method}() (see deadzone_es_ros/core/driver.py)")
    names = getattr(driver, "output_names", None)
    if (not isinstance(names, (tuple, list)) or not names
            or not all(isinstance(n, str) and n for n in names)):
        raise ConfigError(f"parameter 'plant.driver': '{where}': output_names must be a non-empty tuple of "
                          f"names, got {names!r}")
    if outputs is not None and len(names) != outputs:
        raise ConfigError(f"parameter 'plant.driver': '{where}' has {len(names)} outputs "
                          f"({', '.join(names)}); the design model has {outputs}")


def load_driver(config: ExperimentConfig, outputs: int | None = None) -> PlantDriver:
    """The driver ``plant.driver`` names, built with ``plant.driver_options`` (module docstring).
    Every failure (no such file or module, no factory, the factory raising, an object that is
    no driver) is a ConfigError of one line."""
    params = config.parameters
    spec = str(params.get("plant.driver", SIMULATED)).strip()
    options = parse_options(params.get("plant.driver_options", ""))
    if spec == SIMULATED:
        driver = SimulatedDriver(config, options)
    else:
        factory = _factory(spec)
        try:
            driver = factory(config, options)
        except ConfigError as exc:
            raise ConfigError(f"parameter 'plant.driver': '{spec}': {exc}") from None
        except Exception as exc:  # noqa: BLE001 - the driver's own failure (no device, refused): one line
            raise ConfigError(f"parameter 'plant.driver': '{spec}' failed to start: {type(exc).__name__}: "
                              f"{' '.join(str(exc).split())}") from None
    check_driver(driver, spec, outputs)
    return driver


__all__ = ["SIMULATED", "DriverSample", "PlantDriver", "DriverError", "SimulatedDriver", "parse_options",
           "check_driver", "load_driver"]
