"""The live Foxglove view: a Foxglove WebSocket server (foxglove-sdk) streaming a mission live.

`--foxglove [HOST:]PORT` on `console`, `demo`, `fly` and `replay` starts one. It streams the same
channels and schemas the MCAP recorder writes (video, `foxglove.ImageAnnotations`, the scene and
map, plan, events, telemetry): the recorder (`replay.mcap_writer.MissionRecorder`) takes it as its
live sink, and both declare each channel from one `ChannelSpec` (`replay.mcap_channels`). It binds
to 127.0.0.1 unless a host is given (the mission's video is nobody else's business by default),
and says its URL on start. With no client subscribed, nothing is built or sent: the server's
subscribe/unsubscribe callbacks keep a count per topic in Python, and the recorder skips the step
when every count is zero (`MissionRecorder.active`): 1.5 us a step, where asking the SDK each
channel's `has_sinks()` took 7.7 us for the 11 step channels (both at load 30 on 2 cores).
"""

from __future__ import annotations

import threading
from collections import Counter
from typing import TYPE_CHECKING

import foxglove

from pipeline.errors import GcsError
from replay.mcap_channels import ChannelSpec

if TYPE_CHECKING:
    from foxglove.websocket import ChannelView


class _Subscriptions(foxglove.websocket.ServerListener):
    """The server's listener: how many client subscriptions each topic has (server thread)."""

    def __init__(self) -> None:
        self.counts: Counter[str] = Counter()
        self._lock = threading.Lock()

    def on_subscribe(self, client: object, channel: ChannelView) -> None:
        with self._lock:
            self.counts[channel.topic] += 1

    def on_unsubscribe(self, client: object, channel: ChannelView) -> None:
        with self._lock:
            self.counts[channel.topic] -= 1
            if self.counts[channel.topic] <= 0:
                del self.counts[channel.topic]


class LiveView:
    """A running Foxglove WebSocket server with its own logging context (its channels only)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, *, name: str = "uavgcs") -> None:
        self._context = foxglove.Context()
        self._subscribed = _Subscriptions()
        try:
            self._server = foxglove.start_server(
                name=name,
                host=host,
                port=port,
                context=self._context,
                server_listener=self._subscribed,
            )
        except Exception as exc:  # the SDK raises its own error types (port in use, bad host)
            raise GcsError(f"cannot start the Foxglove live view on {host}:{port}: {exc}") from None
        self.host, self.port = host, self._server.port
        self._channels: dict[str, foxglove.Channel] = {}

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    @property
    def app_url(self) -> str:
        """The address that opens this server in the Foxglove app."""
        return self._server.app_url() or self.url

    def describe(self) -> str:
        return f"Foxglove live view at {self.url} (open in Foxglove: {self.app_url})"

    # -- ChannelSink --------------------------------------------------------------------------

    def declare(self, spec: ChannelSpec) -> None:
        self._channel(spec)

    @property
    def active(self) -> bool:
        return bool(self._subscribed.counts)

    def wants(self, topic: str) -> bool:
        # a topic not declared yet is built once, so that writing it advertises it
        return topic in self._subscribed.counts or topic not in self._channels

    def write(self, spec: ChannelSpec, log_time_ns: int, data: bytes) -> None:
        channel = self._channel(spec)
        if spec.topic in self._subscribed.counts:
            channel.log(data, log_time=log_time_ns)

    def _channel(self, spec: ChannelSpec) -> foxglove.Channel:
        channel = self._channels.get(spec.topic)
        if channel is None:
            schema = foxglove.Schema(
                name=spec.schema_name, encoding=spec.schema_encoding, data=spec.schema_data
            )
            channel = foxglove.Channel(
                spec.topic,
                schema=schema,
                message_encoding=spec.message_encoding,
                context=self._context,
            )
            self._channels[spec.topic] = channel
        return channel

    def close(self) -> None:
        for channel in self._channels.values():
            channel.close()
        self._server.stop()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
