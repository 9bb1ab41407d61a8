"""docs/mqtt.md says what the code does: its JSON examples are valid payloads of the documented layouts."""

from __future__ import annotations

import json
import re
from pathlib import Path

from bench.mqtt.commands import COMMANDS, CommandError, parse_command
from bench.mqtt.payloads import SAMPLE_KEYS, decode_telemetry
from bench.mqtt.topics import Topics
from bench.records import EVENT_KINDS, descriptor

DOC = Path(__file__).resolve().parents[2] / "docs" / "mqtt.md"


def json_blocks() -> list[dict]:
    return [json.loads(block) for block in re.findall(r"```json\n(.*?)```", DOC.read_text(), re.S)]


def test_examples_are_valid_payloads() -> None:
    blocks = json_blocks()
    assert all(b["schema"] == "pneumo/v1" for b in blocks)
    (telemetry,) = [b for b in blocks if "samples" in b]
    batch = decode_telemetry(json.dumps(telemetry))
    assert list(telemetry["samples"][0]) == list(SAMPLE_KEYS)
    assert batch.samples[-1].tick == telemetry["last_tick"]
    assert all(b["event"] in EVENT_KINDS for b in blocks if "event" in b)


def test_the_descriptor_example_holds_entries_of_the_descriptor() -> None:
    (example,) = [b["descriptor"] for b in json_blocks() if "descriptor" in b]
    real = descriptor()
    assert example["schema"] == real["schema"] and example.keys() == real.keys()
    for key in ("sample", "stored_sample", "gap", "event"):
        assert example[key] and all(entry in real[key] for entry in example[key]), key


def test_documented_error_reply_is_what_the_code_answers() -> None:
    (error,) = [b for b in json_blocks() if b.get("ok") is False]
    try:
        parse_command(0x10, error["command"], json.dumps({"position_mm": 250.0, "id": error["id"]}).encode())
    except CommandError as exc:
        assert exc.as_reply() == error["error"]
    else:
        raise AssertionError("the documented out-of-range setpoint was accepted")


def test_every_topic_and_command_is_documented() -> None:
    text = DOC.read_text()
    t = Topics("<bench>")
    for topic in (t.availability, t.stats, t.events, t.descriptor):
        assert f"`{topic}`" in text
    for suffix in ("meta", "state", "telemetry", "cmd/<command>", "reply/<command>"):
        assert f"`pneumo/v1/<bench>/<board>/{suffix}`" in text
    for command in COMMANDS:
        assert f"| `{command}` |" in text
