"""The bridge's request counters, in both firmwares: a write is served once, its retry is answered from
the reply cache and counted as such, so a host can prove no write was applied twice."""

from __future__ import annotations

from emulator.assembly import build_bridge
from protocol.codec import Decoder, encode
from protocol.constants import BRIDGE_ADDRESS, DeviceKind, Mode
from protocol.messages import ReadReply, ReadRequest, SyncEntry, SyncWrite, WriteReply, WriteRequest
from protocol.registers import by_name


def a(name: str, kind: DeviceKind = DeviceKind.ACTUATOR) -> int:
    return by_name(name, kind).address


def test_writes_are_served_once_and_retries_answered_from_the_cache() -> None:
    bridge = build_bridge(1, None, "linear", seed=0)
    decoder = Decoder()

    def send(frame: bytes) -> list[object]:
        bridge.receive_bytes(frame)
        return [e for f in bridge.take_outgoing() for e in decoder.feed(f)]

    write = encode(WriteRequest(0x10, 5, [(a("POSITION_SETPOINT"), 12_000)]))
    grant = encode(WriteRequest(BRIDGE_ADDRESS, 6, [(a("CREDIT_TICKS", DeviceKind.BRIDGE), 3)]))
    sync = encode(SyncWrite(0, 7, 0, (SyncEntry(0x10, a("MODE"), int(Mode.IDLE)),)))
    assert all(isinstance(r, WriteReply) for r in (*send(write), *send(write), *send(write)))
    for frame in (grant, grant, sync, sync):
        send(frame)
    read = ReadRequest(
        BRIDGE_ADDRESS,
        8,
        (a("WRITES_SERVED", DeviceKind.BRIDGE), a("RETRIES_ANSWERED", DeviceKind.BRIDGE),
         a("CREDIT_REMAINING", DeviceKind.BRIDGE)),
    )  # fmt: skip
    (reply,) = send(encode(read))
    assert isinstance(reply, ReadReply)
    served, retries, credit = (v for _, v in reply.values)
    assert (served, retries) == (3, 4)  # one write, one grant, one SyncWrite; four retries
    assert credit == 3  # the grant's retry did not add credit again
