"""The board wire protocol, sans-I/O: bytes in, messages out. The register map lives here.

The names most users need are re-exported here; see docs/protocol.md for the wire format.

The names are loaded on first use (a module ``__getattr__``), so that importing one part of the protocol
(``protocol.constants`` for a command line's defaults) does not load the codec and every message.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS: dict[str, str] = {
    "Decoder": "protocol.codec",
    "DecoderStats": "protocol.codec",
    "Event": "protocol.codec",
    "FrameError": "protocol.codec",
    "FrameErrorKind": "protocol.codec",
    "encode": "protocol.codec",
    "BRIDGE_ADDRESS": "protocol.constants",
    "DEFAULT_ACTUATOR_ADDRESS": "protocol.constants",
    "FIXTURE_ADDRESS": "protocol.constants",
    "GENERAL_CALL_ADDRESS": "protocol.constants",
    "NO_REGISTER": "protocol.constants",
    "Capability": "protocol.constants",
    "ControlLaw": "protocol.constants",
    "DeviceKind": "protocol.constants",
    "ErrorCode": "protocol.constants",
    "ExcitationKind": "protocol.constants",
    "FaultBit": "protocol.constants",
    "MessageType": "protocol.constants",
    "Mode": "protocol.constants",
    "StatusBit": "protocol.constants",
    "TimeMode": "protocol.constants",
    "EncodeError": "protocol.errors",
    "IncompatibleVersion": "protocol.errors",
    "MessageError": "protocol.errors",
    "ProtocolError": "protocol.errors",
    "RegisterError": "protocol.errors",
    "BoardSample": "protocol.messages",
    "ErrorReply": "protocol.messages",
    "IdentifyReply": "protocol.messages",
    "IdentifyRequest": "protocol.messages",
    "KeepAlive": "protocol.messages",
    "Message": "protocol.messages",
    "ReadReply": "protocol.messages",
    "ReadRequest": "protocol.messages",
    "RegisterValue": "protocol.messages",
    "StreamConfig": "protocol.messages",
    "SyncEntry": "protocol.messages",
    "SyncWrite": "protocol.messages",
    "Telemetry": "protocol.messages",
    "WriteReply": "protocol.messages",
    "WriteRequest": "protocol.messages",
    "Register": "protocol.register_model",
    "ReplyCache": "protocol.reply_cache",
    "PROTOCOL_VERSION": "protocol.version",
    "check_compatible": "protocol.version",
}
"""Each re-exported name and the module that defines it."""

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})
