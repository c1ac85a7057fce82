"""Foxglove: the live WebSocket server of ``deadzone-es monitor foxglove`` and the Fig 4.5 layout.

ROS-free (the ROS subscriptions are in ``cli/verbs/monitor.py``). Built on the Foxglove SDK for
Python (``foxglove-sdk``): every topic of the topology table is one channel named by its full
ROS name, with its ROS 2 schema (``ros2msg`` text, :func:`.bag.schemas.message_definition`,
the one an MCAP bag of ours carries) and the CDR bytes as they came off DDS (``cdr`` message
encoding), as ``foxglove_bridge`` serves a ROS 2 graph. The Foxglove app then decodes every
message itself: nothing is converted here.

The layout (:func:`fig45_layout`, shipped as ``config/foxglove_layout.json``) is a Foxglove app
layout file ("Import from file…"): four Plot panels, δ̂, θ, J and ξ against time, the panels of
Fig 4.5 (a)–(c) of the thesis plus the gradient estimate ξ (the MOPP filter output that
drives δ̂(k+1) = δ̂(k) − Kξ(k), eq. 3.15).
The same file works on the live server and on any bag of ours: both carry the same topic names
and schemas, and the Plot panels use each message's receive/log time.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Callable

from ..core.topology import BY_NAME, TOPICS, normalize_namespace, resolve
from .bag.schemas import message_definition

#: The WebSocket subprotocol the SDK's server speaks (the Foxglove app and clients must offer it).
SUBPROTOCOL = "foxglove.sdk.v1"
#: Outgoing messages buffered per client before the oldest is dropped (SDK default: 1024). A
#: lockstep run publishes thousands of messages a second; a client a second behind keeps them all.
MESSAGE_BACKLOG = 100_000
#: What the live server prints its address with (tests and users read it).
LISTENING = "foxglove: serving"


class FoxgloveServerError(RuntimeError):
    """The server could not start (port in use, host not resolvable, ...): one line."""


@dataclass(frozen=True)
class ChannelSpec:
    """One Foxglove channel: a topology topic in a namespace."""

    topic: str            # full ROS name, e.g. /robot1/theta
    table_name: str       # the topology table's name, e.g. /theta
    type: str             # pkg/msg/Type
    schema: str           # ros2msg text


def channel_specs(namespace: str = "/") -> list[ChannelSpec]:
    """Every topology topic as it appears in ``namespace`` (/clock stays global), in table order."""
    namespace = normalize_namespace(namespace)
    return [ChannelSpec(resolve(t.name, namespace), t.name, t.type, message_definition(t.type)) for t in TOPICS]


class LiveServer:
    """A started Foxglove WebSocket server with one channel per :class:`ChannelSpec`.

    ``on_event(text)`` hears clients subscribing and unsubscribing (one line each).
    ``sim_time``: the server advertises the ``time`` capability and :meth:`broadcast_time`
    sends the simulated time (/clock), as ``foxglove_bridge`` does with ``use_sim_time``."""

    def __init__(self, specs: list[ChannelSpec], host: str = "127.0.0.1", port: int = 8765,
                 sim_time: bool = False, on_event: Callable[[str], None] | None = None,
                 name: str = "deadzone_es_ros"):
        import foxglove
        from foxglove.websocket import Capability, ServerListener

        say = on_event or (lambda _text: None)

        class Listener(ServerListener):
            def on_subscribe(self, client, channel) -> None:
                say(f"foxglove: client {client.id} subscribed to {channel.topic}")

            def on_unsubscribe(self, client, channel) -> None:
                say(f"foxglove: client {client.id} unsubscribed from {channel.topic}")

        self.context = foxglove.Context()
        self.channels = {}
        for spec in specs:
            schema = foxglove.Schema(name=spec.type, encoding="ros2msg", data=spec.schema.encode("utf-8"))
            self.channels[spec.topic] = foxglove.Channel(spec.topic, schema=schema, message_encoding="cdr",
                                                         context=self.context)
        try:
            self.server = foxglove.start_server(
                name=name, host=host, port=port, context=self.context, server_listener=Listener(),
                capabilities=[Capability.Time] if sim_time else [], supported_encodings=["cdr"],
                message_backlog_size=MESSAGE_BACKLOG)
        except (RuntimeError, OverflowError, ValueError) as exc:
            detail = str(exc).removeprefix("FoxgloveError: ")
            raise FoxgloveServerError(f"cannot serve on {host}:{port}: {detail}") from None
        self.host = host
        self.port = self.server.port

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    def log(self, topic: str, data: bytes, log_time: int | None = None) -> None:
        """Send one message (CDR bytes) on ``topic``'s channel to its subscribers; ``log_time`` [ns]
        (None: now, the receive time)."""
        self.channels[topic].log(bytes(data), log_time=log_time)

    def broadcast_time(self, ns: int) -> None:
        self.server.broadcast_time(ns)

    def stop(self) -> None:
        self.server.stop()
        for channel in self.channels.values():
            channel.close()


# ----------------------------------------------------------------------------------------------
# The layout
# ----------------------------------------------------------------------------------------------

#: The panels of the layout, top to bottom: (series topic of the table, panel title). Fig 4.5 of
#: the thesis: (a) δ̂, (b) θ, (c) J; and ξ, the gradient estimate that drives δ̂ (eq. 3.15).
FIG45_PANELS = (
    ("/delta_hat", "(a) tuned dead-zone compensator parameter δ̂"),
    ("/theta", "(b) body angle θ [rad]"),
    ("/cost", "(c) cost function J (RMS of θ over N samples)"),
    ("/gradient", "(d) estimated gradient ξ (MOPP filter output)"),
)


def _panel_id(table_name: str) -> str:
    return "Plot!" + table_name.strip("/").replace("_", "")


def _split(ids: list[str]) -> dict | str:
    """A column of equal panels as the app's binary split tree (first, second, splitPercentage)."""
    if len(ids) == 1:
        return ids[0]
    return {"direction": "column", "first": ids[0], "second": _split(ids[1:]),
            "splitPercentage": round(100.0 / len(ids), 3)}


def fig45_layout(namespace: str = "/") -> dict:
    """The Foxglove app layout of the Fig 4.5 panels for a graph in ``namespace``: one Plot panel
    per :data:`FIG45_PANELS` row, its series ``<topic>.data`` against the message time."""
    namespace = normalize_namespace(namespace)
    config = {}
    for table_name, title in FIG45_PANELS:
        topic = BY_NAME[table_name]
        config[_panel_id(table_name)] = {
            "foxglovePanelTitle": title,
            "paths": [{"value": f"{resolve(table_name, namespace)}.data", "enabled": True,
                       "timestampMethod": "receiveTime", "label": topic.label or topic.series}],
            "xAxisVal": "timestamp",
            "showXAxisLabels": True,
            "showYAxisLabels": True,
            "showLegend": True,
            "legendDisplay": "floating",
            "showPlotValuesInLegend": True,
            "isSynced": True,
            "sidebarDimension": 240,
        }
    return {
        "configById": config,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1},
        "layout": _split(list(config)),
    }


def layout_json(namespace: str = "/") -> str:
    """:func:`fig45_layout` as the text of ``config/foxglove_layout.json``."""
    return json.dumps(fig45_layout(namespace), indent=2, ensure_ascii=False) + "\n"


def plot_panels(layout: dict) -> list[tuple[str, list[dict]]]:
    """(title, series) of every Plot panel of an app layout, in the order of its split tree
    (top to bottom); a series is the ``paths`` entry (``value`` is ``/topic.field``)."""
    order: list[str] = []

    def walk(node):
        if isinstance(node, str):
            order.append(node)
        else:
            walk(node["first"])
            walk(node["second"])

    walk(layout["layout"])
    return [(layout["configById"][pid].get("foxglovePanelTitle", pid), layout["configById"][pid]["paths"])
            for pid in order if pid.startswith("Plot!")]


__all__ = ["SUBPROTOCOL", "MESSAGE_BACKLOG", "LISTENING", "FoxgloveServerError", "ChannelSpec", "channel_specs",
           "LiveServer", "FIG45_PANELS", "fig45_layout", "layout_json", "plot_panels"]
