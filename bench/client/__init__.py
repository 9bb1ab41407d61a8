"""The async board client: request/reply with retries, telemetry fan-out, device time, fixture."""

from bench.client.board_client import BoardClient
from bench.client.fanout import TelemetryStats
from bench.client.identity import DeviceIdentity
from bench.client.requests import RequestStats
from bench.client.stream import TelemetryStream
from bench.records import Gap, TelemetrySample

__all__ = [
    "BoardClient",
    "DeviceIdentity",
    "Gap",
    "RequestStats",
    "TelemetrySample",
    "TelemetryStats",
    "TelemetryStream",
]
