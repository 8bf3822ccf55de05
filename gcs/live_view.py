"""The live Foxglove view: a Foxglove WebSocket server (foxglove-sdk) streaming a mission live.

`--foxglove [HOST:]PORT` on `console`, `demo`, `fly` and `replay` starts one. It streams the same
channels and schemas the MCAP recorder writes (video, `foxglove.ImageAnnotations`, the scene and
map, plan, events, telemetry): the recorder (`replay.mcap_writer.MissionRecorder`) takes it as its
live sink, and both declare each channel from one `ChannelSpec` (`replay.mcap_channels`). It binds
to 127.0.0.1 unless a host is given (the mission's video is nobody else's business by default),
and says its URL on start. With no client subscribed, nothing is built or sent: each channel's
`has_sinks()` is false and the recorder skips the step (`MissionRecorder.active`).
"""

from __future__ import annotations

import foxglove

from pipeline.errors import ConfigError, GcsError
from replay.mcap_channels import ChannelSpec

DEFAULT_HOST = "127.0.0.1"


def parse_address(text: str) -> tuple[str, int]:
    """`PORT` or `HOST:PORT` (`[::1]:PORT` for IPv6) -> (host, port); port 0 picks a free one."""
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = DEFAULT_HOST, text
    host = host.strip("[]") or DEFAULT_HOST
    try:
        number = int(port)
    except ValueError:
        raise ConfigError(f"--foxglove {text!r}: expected [HOST:]PORT, e.g. 8765") from None
    if not 0 <= number <= 65535:
        raise ConfigError(f"--foxglove {text!r}: the port must be 0..65535")
    return host, number


class LiveView:
    """A running Foxglove WebSocket server with its own logging context (its channels only)."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = 8765, *, name: str = "uavgcs") -> None:
        self._context = foxglove.Context()
        try:
            self._server = foxglove.start_server(
                name=name, host=host, port=port, context=self._context
            )
        except Exception as exc:  # the SDK raises its own error types (port in use, bad host)
            raise GcsError(f"cannot start the Foxglove live view on {host}:{port}: {exc}") from None
        self.host, self.port = host, self._server.port
        self._channels: dict[str, foxglove.Channel] = {}

    @classmethod
    def start(cls, address: str) -> LiveView:
        host, port = parse_address(address)
        return cls(host, port)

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
        return any(c.has_sinks() for c in self._channels.values())

    def wants(self, topic: str) -> bool:
        channel = self._channels.get(topic)
        return channel is None or channel.has_sinks()  # a new topic: declare it, then ask

    def write(self, spec: ChannelSpec, log_time_ns: int, data: bytes) -> None:
        channel = self._channel(spec)
        if channel.has_sinks():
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
