"""A Foxglove layout's Plot panels drawn from a bag with matplotlib: what the app shows.

    python -m deadzone_es_ros.io.foxglove_preview BAG OUT.png [--layout config/foxglove_layout.json]

The layout is read as the app reads it: the split tree places the panels (direction and
``splitPercentage`` of every split), each Plot panel draws its ``paths`` (``/topic.field``, the
field a dotted path into the decoded message) against the message's receive (log) time, in
seconds from the bag's first message, as a Timestamp plot does; the panel title and the series
labels are the layout's. Only Plot panels with ``xAxisVal: timestamp`` are drawn (the layout of
this project has no other). Used by ``scripts/foxglove_preview`` for docs/foxglove.md.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from .bag import BagError, BagReader


def _rects(node, rect, out):
    """(panel id, (x, y, w, h)) of every leaf of the split tree in ``rect`` (figure fractions)."""
    if isinstance(node, str):
        out.append((node, rect))
        return out
    x, y, w, h = rect
    share = float(node.get("splitPercentage", 50.0)) / 100.0
    if node.get("direction", "row") == "column":          # first on top
        _rects(node["first"], (x, y + h * (1 - share), w, h * share), out)
        _rects(node["second"], (x, y, w, h * (1 - share)), out)
    else:                                                  # first on the left
        _rects(node["first"], (x, y, w * share, h), out)
        _rects(node["second"], (x + w * share, y, w * (1 - share), h), out)
    return out


def _split_path(value: str, topics) -> tuple[str, list[str]]:
    """``/robot1/delta_hat.data`` -> (``/robot1/delta_hat``, [``data``]): the longest topic prefix."""
    for topic in sorted(topics, key=len, reverse=True):
        if value.startswith(topic + "."):
            return topic, value[len(topic) + 1:].split(".")
    raise BagError(f"series '{value}': no topic of the bag is its prefix")


def series_from_bag(reader: BagReader, values: list[str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """value -> (log times [ns], field values) of every series ``/topic.field...`` in ``values``."""
    wanted = {value: _split_path(value, reader.topics()) for value in values}
    topics = {topic for topic, _ in wanted.values()}
    found: dict[str, tuple[list[int], list[float]]] = {value: ([], []) for value in values}
    for message in reader.messages(topics):
        decoded = None
        for value, (topic, fields) in wanted.items():
            if topic != message.topic:
                continue
            if fields == ["data"] and message.type == "std_msgs/msg/Float64":
                item = message.float64()          # the one double, read without a decoder
            else:
                decoded = decoded if decoded is not None else message.decode()
                item = decoded
                for name in fields:
                    item = getattr(item, name)
            found[value][0].append(message.log_time)
            found[value][1].append(float(item))
    return {value: (np.asarray(t, dtype=np.int64), np.asarray(v, dtype=float)) for value, (t, v) in found.items()}


def render(layout: dict, bag: str, out: str, title: str | None = None) -> str:
    """Draw ``layout``'s Plot panels from ``bag`` into the PNG ``out``; returns ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    reader = BagReader(bag)
    panels = [(pid, rect) for pid, rect in _rects(layout["layout"], (0.0, 0.0, 1.0, 1.0), [])
              if pid.startswith("Plot!")]
    configs = {pid: layout["configById"][pid] for pid, _ in panels}
    values = [s["value"] for c in configs.values() for s in c.get("paths", []) if s.get("enabled", True)]
    data = series_from_bag(reader, values)
    starts = [t[0] for t, _ in data.values() if len(t)]
    if not starts:
        raise BagError(f"bag '{bag}' has no message on the layout's topics")
    start = min(starts)
    fig = plt.figure(figsize=(9, 10))
    top = 0.95 if title else 1.0
    for pid, (x, y, w, h) in panels:
        config = configs[pid]
        # margins inside the panel's cell: room for the title and the tick labels
        ax = fig.add_axes((x + 0.09 * w + 0.02, y * top + 0.045 * top, w * 0.88 - 0.02, h * top - 0.09 * top))
        for index, series in enumerate(s for s in config.get("paths", []) if s.get("enabled", True)):
            times, ys = data[series["value"]]
            ax.plot((times - start) * 1e-9, ys, linewidth=0.8, color=series.get("color", f"C{index}"),
                    label=series.get("label") or series["value"])
        ax.set_title(config.get("foxglovePanelTitle", pid), fontsize=9, loc="left")
        if config.get("showLegend", True):
            ax.legend(loc="upper right", fontsize=8)
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("receive time [s from the bag's start]", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=11, y=0.99)
    from .atomic_file import replaced_atomically

    try:
        with replaced_atomically(out) as tmp:
            fig.savefig(tmp, dpi=100)
    finally:
        plt.close(fig)
    if reader.truncation:
        print(f"bag '{bag}' is {reader.truncation}: drew its readable part", file=sys.stderr)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m deadzone_es_ros.io.foxglove_preview", description=__doc__.split("\n")[0])
    parser.add_argument("bag", metavar="BAG")
    parser.add_argument("out", metavar="PNG")
    parser.add_argument("--layout", default=None, metavar="JSON",
                        help="Foxglove layout (default: the package's config/foxglove_layout.json)")
    parser.add_argument("--title", default=None)
    args = parser.parse_args(argv)
    try:
        if args.layout is None:
            from .parameter_files import default_config_path

            args.layout = default_config_path("foxglove_layout.json")
        with open(args.layout, encoding="utf-8") as handle:
            layout = json.load(handle)
        print(render(layout, args.bag, args.out, args.title))
    except (OSError, ValueError, KeyError, BagError) as exc:
        print(f"foxglove_preview: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
