"""The MQTT view of the bench: telemetry out, guarded commands in. Never the record of truth.

Producers use :func:`attach_mqtt` / :class:`MqttSink` (non-blocking); ``pneumo-bench bridge`` is
:func:`bench.mqtt.bridge.run_bridge`. Topics and payloads: docs/mqtt.md.
"""

from bench.mqtt.connection import BrokerRefused
from bench.mqtt.publisher import MqttPublisher, PublisherStats
from bench.mqtt.settings import MqttSettings, MqttUrlError, parse_mqtt_url
from bench.mqtt.sink import MqttSink, attach_mqtt
from bench.mqtt.topics import TopicError, Topics

__all__ = [
    "BrokerRefused",
    "MqttPublisher",
    "MqttSettings",
    "MqttSink",
    "MqttUrlError",
    "PublisherStats",
    "TopicError",
    "Topics",
    "attach_mqtt",
    "parse_mqtt_url",
]
