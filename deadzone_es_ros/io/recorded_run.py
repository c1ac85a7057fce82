"""A recorded run read back from a bag: its loop signals (step-indexed) and its configuration.

The configuration is rebuilt from the bag's ``deadzone_es_ros.run`` record with
:func:`core.config.build_config`, so a bag recorded by an earlier version (old parameter
names, parameters that did not exist yet) reads as that version ran it: old names are
renamed and missing parameters take their defaults.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..core.topology import SERIES_TOPICS
from .bag.errors import BagError
from .bag.layout import RECORDING_METADATA_NAME, RUN_METADATA_NAME
from .bag.reader import BagReader, Truncation, read_float_series

#: series name -> topic of every per-step series (topology table).
RUN_SIGNAL_TOPICS = SERIES_TOPICS
#: Series a run cannot be summarised without; the run is cut to the shortest of them.
REQUIRED_SERIES = ("theta", "delta_hat", "cost", "gradient")


@dataclass
class RecordedRun:
    """The loop signals of a recorded run, step-indexed (n-th message = step n), and its settings."""

    bag: Path
    config: Any                      # the ExperimentConfig the run was recorded with
    signals: dict[str, Any]          # theta, u, delta, delta_hat, cost, gradient -> numpy arrays
    steps: int
    sample_time: float
    cost_window: int
    es_start_step: int
    true_dead_zone: float | None
    model: str | None
    mode: str | None
    run_metadata: dict | None
    wall_time_s: float | None
    truncation: Truncation | None
    warning: str | None = None       # what the reader worked around (e.g. a damaged metadata.yaml)
    topics: dict = field(default_factory=dict)   # full topic name -> TopicInfo (counts, log-time spans)

    @property
    def time(self):
        import numpy as np

        return np.arange(self.steps) * self.sample_time

    def __getitem__(self, name: str):
        return self.signals[name]


def recorded_wall_time_s(reader: BagReader) -> float | None:
    """The wall-clock span of the /theta samples from the recorder's reception report (the
    definition ``deadzone-es run`` uses); None without the report."""
    recording = reader.recording_metadata() or {}
    topics = recording.get("topics") or {}
    theta_stats = (topics.get(SERIES_TOPICS["theta"]) if isinstance(topics, dict) else None) or {}
    first, last = ((theta_stats.get("first_wall_ns"), theta_stats.get("last_wall_ns"))
                   if isinstance(theta_stats, dict) else (None, None))
    if not isinstance(topics, dict) or not isinstance(theta_stats, dict) or any(
            v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))) for v in (first, last)):
        raise BagError(f"bag '{reader.path}': the '{RECORDING_METADATA_NAME}' record's 'topics' must map "
                       "topic names to reception statistics (first_wall_ns, last_wall_ns: numbers)")
    return (last - first) / 1e9 if first is not None and last is not None else None


def load_recorded_run(path: str | os.PathLike, namespace: str | None = None) -> RecordedRun:
    """Read a bag's loop signals and the configuration it was recorded with.

    The configuration (sample time, cost window N, ES start step, model, true dead-zone, …)
    is ``build_config`` of the ``deadzone_es_ros.run`` record's ``parameters``. The series are
    cut to the shortest required one, so a truncated bag gives its readable prefix
    (``truncation`` says so); /u or /delta, when shorter or not recorded, are NaN-padded.
    The topics are read in ``namespace`` (/robot1: /robot1/theta …); None: the namespace the
    run metadata records (the graph's, ``deadzone-es run --namespace``), else the root.
    """
    import numpy as np

    from ..core.config import ConfigError, build_config

    from ..core.topology import resolve

    reader = BagReader(path)
    run = reader.run_metadata()
    if reader.truncation is not None and not reader.topics():
        raise BagError(f"'{reader.path}' is not a readable MCAP file: {reader.truncation.reason}")
    if namespace is None:                                 # a graph recorded in /robot1: /robot1/theta
        namespace = (run or {}).get("namespace") or "/"
    names = {name: resolve(topic, namespace) for name, topic in RUN_SIGNAL_TOPICS.items()}
    series = read_float_series(reader, names.values())
    truncation = reader.truncation
    if run is None:
        raise BagError(f"bag '{reader.path}' has no '{RUN_METADATA_NAME}' metadata record (its recorder got "
                       "no parameters from the graph's nodes: record with 'deadzone-es run --record', with "
                       "the recorder in the graph's namespace, or give the recorder's run_metadata parameter)")
    params = run.get("parameters") or {}
    try:
        config = build_config(params)
    except ConfigError as exc:
        raise BagError(f"bag '{reader.path}': the run metadata's parameters are invalid: {exc}") from None
    theta_topic = names["theta"]
    if not series[theta_topic]:
        recorded = sorted(name for name, info in reader.topics().items() if info.count)
        raise BagError(f"bag '{reader.path}' has no {theta_topic} samples"
                       + (f" ({truncation})" if truncation else "")
                       + (f"; it has {', '.join(recorded)} (give --namespace?)" if recorded else ""))
    steps = min(len(series[names[name]]) for name in REQUIRED_SERIES)
    signals = {}
    for name, topic in names.items():
        values = np.asarray(series[topic][:steps], dtype=float)
        if len(values) < steps:          # /u or /delta not recorded: pad so shapes agree
            values = np.concatenate([values, np.full(steps - len(values), np.nan)])
        signals[name] = values
    return RecordedRun(reader.path, config, signals, steps, config.sample_time, config.seeker.cost_window,
                       config.seeker.start_step, config.plant.true_dead_zone, config.plant.model,
                       run.get("mode"), run, recorded_wall_time_s(reader), truncation, reader.warning,
                       reader.topics())       # the series pass counted every topic: no second pass


__all__ = ["RecordedRun", "load_recorded_run", "recorded_wall_time_s", "RUN_SIGNAL_TOPICS"]
