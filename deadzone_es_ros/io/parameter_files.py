"""ROS 2 parameter files (``<node>: ros__parameters: …``) read without ROS.

:func:`load_parameter_files` flattens and merges them (later files override earlier ones, as
repeated ``--params-file`` do in rcl) into the ``{dotted name: value}`` map that
:func:`deadzone_es_ros.core.config.build_config` checks; :func:`load_config` does both.
:func:`parameter_file_text` writes the parameter table back out as a commented file.
"""

from __future__ import annotations

import math
import os
import sys
from typing import Any, Iterable, Mapping

import yaml

from ..core.config import ExperimentConfig, build_config
from ..core.errors import ConfigError
from ..core.parameters import PARAMETERS, canonical_names


def _flatten(prefix: str, tree: Mapping[str, Any], out: dict[str, Any]) -> None:
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            _flatten(name + ".", value, out)
        else:
            out[name] = value


def parse_parameter_yaml(text: str, source: str = "<string>") -> dict[str, Any]:
    """Flatten every ``ros__parameters`` block of a ROS 2 parameter file into dotted names."""
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{source}: not valid YAML: {' '.join(str(exc).split())}") from None
    if not isinstance(document, Mapping):
        raise ConfigError(f"{source}: expected '<node>: ros__parameters: …' mappings")
    flat: dict[str, Any] = {}
    found = False
    for body in document.values():
        if isinstance(body, Mapping) and isinstance(body.get("ros__parameters"), Mapping):
            found = True
            _flatten("", body["ros__parameters"], flat)
    if not found:
        raise ConfigError(f"{source}: no 'ros__parameters' block found")
    return flat


def load_parameter_files(paths: Iterable[str]) -> dict[str, Any]:
    """Read and merge ROS 2 parameter files; later files override earlier ones. No files: {}."""
    merged: dict[str, Any] = {}
    for path in paths:
        try:
            with open(path, encoding="utf-8") as handle:
                text = handle.read()
        except OSError as exc:
            raise ConfigError(f"cannot read configuration '{path}': {exc.strerror}") from None
        except UnicodeDecodeError:
            raise ConfigError(f"cannot read configuration '{path}': not a UTF-8 text file") from None
        merged.update(canonical_names(parse_parameter_yaml(text, path)))   # old names, per file
    return merged


def load_config(paths: Iterable[str], **overrides: Any) -> ExperimentConfig:
    """Load parameter files, apply non-None overrides (dotted names) and validate."""
    params = load_parameter_files(paths)
    params.update({k: v for k, v in overrides.items() if v is not None})
    return build_config(params)


def default_config_path(name: str = "physical.yaml") -> str:
    """Where the package's own ``config/<name>`` is: the source tree (editable install) or
    ``<prefix>/share/deadzone_es_ros/config`` (pip or colcon install)."""
    package = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    candidates = [os.path.join(os.path.dirname(package), "config", name),
                  os.path.join(sys.prefix, "share", "deadzone_es_ros", "config", name)]
    try:  # a colcon install: the ament index knows the prefix
        from ament_index_python.packages import get_package_share_directory

        candidates.append(os.path.join(get_package_share_directory("deadzone_es_ros"), "config", name))
    except Exception:  # noqa: BLE001 - not a ROS install, or the package is not in the index
        pass
    for path in candidates:
        if os.path.isfile(path):
            return path
    raise ConfigError(f"cannot find the package's {name}; give --config FILE")


def yaml_value(value: Any) -> str:
    """A value as rcl's YAML 1.1 parser reads it back with the right type (``-p name:=value``
    literals and parameter files): doubles keep a decimal point, strings are quoted."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return {math.inf: ".inf", -math.inf: "-.inf"}.get(value, ".nan")
        text = repr(value)
        if "e" in text and "." not in text.split("e")[0]:      # 1e-05 is a string in YAML 1.1
            mantissa, exponent = text.split("e")
            text = f"{mantissa}.0e{exponent}"
        return text
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(yaml_value(v) for v in value) + "]"
    import json

    return json.dumps(str(value))     # a quoted string: 'on', 'no', 'y' stay strings


def parameter_file_text(values: Mapping[str, Any] | None = None, node: str = "/**") -> str:
    """A ROS 2 parameter file holding every parameter (``values`` or the defaults), one
    commented line each, grouped by their dotted prefix."""
    lines = [f"{node}:", "  ros__parameters:"]
    current: tuple[str, ...] = ()
    # each group once, where its first parameter is in the table (a YAML mapping may not repeat
    # a key: a second 'plant:' block would hide the first one's values)
    first_seen: dict[tuple[str, ...], int] = {}
    for index, spec in enumerate(PARAMETERS):
        parts = tuple(spec.name.split(".")[:-1])
        for depth in range(1, len(parts) + 1):
            first_seen.setdefault(parts[:depth], index)
    order = sorted(range(len(PARAMETERS)), key=lambda i: tuple(
        first_seen[tuple(PARAMETERS[i].name.split(".")[:d])] for d in range(1, PARAMETERS[i].name.count(".") + 1)))
    for spec in (PARAMETERS[i] for i in order):
        *groups, leaf = spec.name.split(".")
        groups = tuple(groups)
        if groups != current:
            for depth, group in enumerate(groups):
                if current[:depth + 1] != groups[:depth + 1]:
                    lines.append("    " + "  " * depth + f"{group}:")
            current = groups
        value = spec.default if values is None else values.get(spec.name, spec.default)
        indent = "    " + "  " * len(groups)
        lines.append(f"{indent}{leaf}: {yaml_value(value)}    # {spec.description}")
    return "\n".join(lines) + "\n"


__all__ = ["parse_parameter_yaml", "load_parameter_files", "load_config", "default_config_path",
           "yaml_value", "parameter_file_text"]
