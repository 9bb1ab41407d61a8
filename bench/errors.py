"""The bench's exceptions: every failure a user can meet, each with a message that says what to do.

All derive from :class:`BenchError`; the command line maps :class:`LinkError` and :class:`DeviceError`
to exit code 1 and :class:`UsageError` to exit code 2.
"""

from __future__ import annotations

from collections.abc import Mapping

from protocol.constants import FAULT_DOCS, FaultBit

DIALOUT_HINT: str = "sudo usermod -aG dialout $USER, then log out and in again"
"""How a Linux user gets access to serial devices (group ``dialout``)."""


class BenchError(Exception):
    """Base class of every error the bench raises on purpose."""


class UsageError(BenchError):
    """The caller asked for something invalid (a bad argument, an unknown register name)."""


# --- the link ------------------------------------------------------------------------------------------
class LinkError(BenchError):
    """The serial link cannot be opened or is no longer usable."""


class PortNotFound(LinkError):
    """The port named by the URL does not exist (or nothing listens at a socket:// address)."""

    def __init__(self, url: str, detail: str = "") -> None:
        self.url = url
        extra = f" ({detail})" if detail else ""
        super().__init__(f"serial port {url!r} not found{extra}")


class PortPermissionDenied(LinkError):
    """The port exists but this user may not open it."""

    def __init__(self, url: str) -> None:
        self.url = url
        super().__init__(
            f"permission denied opening serial port {url!r}: join the dialout group ({DIALOUT_HINT})"
        )


class PortBusy(LinkError):
    """Another program holds the port, or another host holds the bridge behind it."""

    def __init__(self, url: str, detail: str = "") -> None:
        self.url = url
        self.detail = detail or "another program has it open"
        super().__init__(f"serial port {url!r} is busy: {self.detail}")


class BadPortUrl(LinkError, UsageError):
    """The URL is not something pyserial can open."""

    def __init__(self, url: str, detail: str) -> None:
        self.url = url
        super().__init__(f"cannot use port {url!r}: {detail}")


class DeviceDisconnected(LinkError):
    """The device went away while the link was open (unplugged, emulator stopped)."""

    def __init__(self, url: str, detail: str = "") -> None:
        self.url = url
        extra = f" ({detail})" if detail else ""
        super().__init__(f"device disconnected: {url}{extra}")


class LinkClosed(LinkError):
    """The link was closed by this program; nothing more can be sent or received on it."""


# --- the device ---------------------------------------------------------------------------------------
class DeviceError(BenchError):
    """The board answered with a protocol error (the request was refused and changed nothing)."""

    def __init__(
        self,
        address: int,
        code: int,
        code_name: str,
        register: str | None = None,
        detail: str = "",
    ) -> None:
        self.address = address
        self.code = code
        self.code_name = code_name
        self.register = register
        where = f" register {register}" if register else ""
        extra = f": {detail}" if detail else ""
        super().__init__(
            f"board 0x{address:02X} refused the request ({code_name}, code {code}){where}{extra}"
        )


class BoardNotIdle(UsageError):
    """The board runs a mode other than idle: someone is using it, so a command that writes its settings
    (gains, a valve calibration) does not take it over."""


class VerifyFailed(DeviceError):
    """The registers read back differ from what was written."""

    def __init__(self, address: int, mismatches: Mapping[str, tuple[int, int]]) -> None:
        detail = ", ".join(f"{name} wrote {w} read {r}" for name, (w, r) in mismatches.items())
        super().__init__(address, -1, "VERIFY_FAILED", None, f"read-back differs: {detail}")
        self.mismatches = dict(mismatches)


class FaultActive(DeviceError):
    """The board refused to enter an active mode because a fault is latched: names the faults and how to
    clear them."""

    def __init__(self, refused: DeviceError, faults: int) -> None:
        self.address = refused.address
        self.code = refused.code
        self.code_name = refused.code_name
        self.register = refused.register
        self.faults = faults
        latched = [flag for flag in FaultBit if faults & flag and flag.name]
        named = "; ".join(f"{flag.name} ({FAULT_DOCS[flag].rstrip('.')})" for flag in latched) or (
            f"FAULTS = 0x{faults:02X}"
        )
        Exception.__init__(
            self,
            f"{refused}: a latched fault forbids an active mode: {named}. Clear it once the cause is gone: "
            f"pneumo-bench set --port URL --board 0x{refused.address:02X} --clear-faults "
            "(from Python: write CLEAR_FAULTS = 255)",
        )


class NoAnswer(DeviceError):
    """No valid reply after every retry: a link that loses frames (when this link has carried answers or
    damaged frames: the counts say so), or wrong device, wrong baud rate, no board at that address.

    ``answered`` and ``requests``: the requests this link has had answered and sent before this one;
    ``retries``: the attempts they needed beyond the first; ``damaged``: the frames that arrived damaged (bad
    CRC or framing)."""

    def __init__(
        self,
        address: int,
        what: str,
        attempts: int,
        timeout_s: float,
        *,
        answered: int = 0,
        requests: int = 0,
        retries: int = 0,
        damaged: int = 0,
    ) -> None:
        self.address = address
        self.code = -1
        self.code_name = "NO_ANSWER"
        self.register = None
        self.attempts = attempts
        self.answered = answered
        self.retries = retries
        self.damaged = damaged
        head = f"no answer from 0x{address:02X} to {what} after {attempts} attempts"
        head += f" ({timeout_s:.3f} s in all)"
        if answered or damaged:
            counts = f"{damaged} frames received damaged"
            if requests:
                counts = f"{answered} of {requests} earlier requests answered, {retries} retries; " + counts
            else:
                counts = f"no request answered yet; {counts}"
            why = (
                f"the link is losing frames ({counts}): check the cable and its connectors, interference "
                "and the baud rate at both ends (on the emulator: its link faults, LINK_DROP_PPM and "
                "LINK_BER_PPM)"
            )
        else:
            why = "is this a pneumo-hil board, at this baud rate?"
        Exception.__init__(self, f"{head}: {why}")


class WrongDevice(DeviceError):
    """Something answered, but not as a pneumo-hil board of the expected kind."""

    def __init__(self, address: int, detail: str) -> None:
        self.address = address
        self.code = -1
        self.code_name = "WRONG_DEVICE"
        self.register = None
        Exception.__init__(self, f"wrong device at 0x{address:02X}: {detail}")


class IncompatibleProtocol(DeviceError):
    """The board speaks another protocol major version than this bench."""

    def __init__(self, address: int, detail: str) -> None:
        self.address = address
        self.code = -1
        self.code_name = "INCOMPATIBLE_PROTOCOL"
        self.register = None
        Exception.__init__(self, f"board 0x{address:02X}: {detail}")


class FixtureAbsent(DeviceError):
    """A fixture step was asked for but there is no simulation fixture (real hardware)."""

    def __init__(self, address: int) -> None:
        self.address = address
        self.code = -1
        self.code_name = "NO_FIXTURE"
        self.register = None
        Exception.__init__(
            self,
            f"no simulation fixture at 0x{address:02X}: this is real hardware, ask the operator instead",
        )


# --- the launcher and store ---------------------------------------------------------------------------
class EmulatorStartError(BenchError):
    """The built-in emulator did not start (its stderr tail is in the message)."""


class StoreError(BenchError):
    """A run database cannot be used (not a run database, unknown run id, closed writer)."""


# --- register names and values (checked before anything is sent) --------------------------------------
class UnknownRegister(UsageError):
    """No register of that name on the device kind at that address."""

    def __init__(self, address: int, name: str, kind: str) -> None:
        self.address = address
        self.register = name
        super().__init__(f"no register named {name!r} on the {kind} at 0x{address:02X}")


class InvalidRegisterValue(UsageError):
    """A value the bench refuses before sending: wrong access or out of the register's range.

    ``code`` is the protocol error code the board would answer with.
    """

    def __init__(self, address: int, register: str, code: int, detail: str) -> None:
        self.address = address
        self.register = register
        self.code = code
        super().__init__(f"register {register} at 0x{address:02X}: {detail}")
