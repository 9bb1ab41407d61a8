"""The emulated I2C bus between the bridge and the devices behind it: bytes in, bytes out (``protocol.i2c``).

The bridge (Python :class:`emulator.bus.bridge.Bridge` or the C one, :class:`emulator.cfirmware.bridge.
CBridge`) reaches every device only through :meth:`I2CBus.transfer` and :meth:`I2CBus.general_call`, so
neither the bus nor the bridge knows which firmware runs on a board. An actuator board sits on the bus as a
:class:`BoardSlot`: its firmware (the Python ``Board`` or the C ``CBoard``, anything with the
:class:`BoardFirmware` methods) on its plant, which is the board's hardware: the TICK general call runs the
firmware's control period on the plant's sensors and steps the plant with the duty.

Timing as on hardware (protocol/i2c.py): a board takes a write at once and builds its answer in its main
loop; until then a read gets the busy answer (length 0) and the master reads again every ``POLL_US``, for
at most ``ANSWER_TIMEOUT_US``, then gives up (BUS_TIMEOUT). So the bus asks each slot how long its
board's answer took (:attr:`BoardSlot.answer_us`): the firmware's own measure where it has one (the AVR
image in simavr counts its cycles and does the polling itself, :mod:`emulator.cfirmware.avr`), else the
slot's parameter (0 by default: a host CPU answers at once). An answer later than the timeout reaches the
bridge as the busy answer, exactly as the master's last read would; the bridges (Python and C) then answer
the host BUS_TIMEOUT. The worst answer time per command is kept (:attr:`BoardSlot.worst_answer_us`).

The bus also gives the emulator its view of what hangs on it (:attr:`I2CBus.boards`, :attr:`I2CBus.plants`,
:attr:`I2CBus.fixture`): the app logs fault changes from there and tests look in; the bridge never does.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

from emulator.bus.fixture import FixtureDevice
from emulator.plant.base import Plant
from protocol import i2c


class BoardFirmware(Protocol):
    """What a board's firmware offers the bus and the emulator (the Python ``Board``, the C ``CBoard``)."""

    address: int

    @property
    def mode(self) -> int: ...
    @property
    def faults(self) -> int: ...
    def observe(self, plant: Plant) -> None: ...
    def tick(self, plant: Plant) -> None: ...
    def i2c_transfer(self, tx: bytes) -> bytes | None: ...
    def i2c_general_call(self, data: bytes) -> bool: ...


class BoardSlot:
    """One actuator board on the bus: ``firmware`` running on ``plant`` (read once at power-up).

    ``answer_us`` is how long the board takes to build an answer when its firmware does not measure it
    itself (a firmware with an ``answer_us`` attribute reports the time of the transaction it just
    answered, and polls for it with the master's timeout, which it gets from here as
    ``answer_timeout_us``); ``timeout_us`` is the master's (protocol/i2c.py).

    Before each control period the slot tells the plant when the board has entered another control mode
    since the last one (``Plant.control_mode_changed``): the linear plant restarts its models at rest there,
    a physical plant ignores it (docs/plant.md, "The linear plant").
    """

    __slots__ = ("_measured", "_mode", "_timeout_us", "answer_us", "firmware", "plant", "worst_answer_us")

    def __init__(
        self,
        firmware: BoardFirmware,
        plant: Plant,
        *,
        answer_us: int = 0,
        timeout_us: int = i2c.ANSWER_TIMEOUT_US,
    ) -> None:
        self.firmware = firmware
        self.plant = plant
        self.answer_us = answer_us
        self.worst_answer_us: dict[int, int] = {}
        """Command byte -> the longest answer time seen (us), of the transactions that have an answer."""
        self._measured = hasattr(firmware, "answer_us")
        self.timeout_us = timeout_us
        firmware.observe(plant)
        self._mode = firmware.mode

    @property
    def timeout_us(self) -> int:
        """How long the master waits for an answer (and retries a NACKed address)."""
        return self._timeout_us

    @timeout_us.setter
    def timeout_us(self, value: int) -> None:
        self._timeout_us = value
        if self._measured:
            self.firmware.answer_timeout_us = value  # type: ignore[attr-defined]

    def i2c_transfer(self, tx: bytes) -> bytes | None:
        answer = self.firmware.i2c_transfer(tx)
        if not answer:
            return answer  # none expected (FEED, the scan's probe), or None: the address was NACKed
        took = int(self.firmware.answer_us) if self._measured else self.answer_us  # type: ignore[attr-defined]
        command = tx[0]
        if took > self.worst_answer_us.get(command, -1):
            self.worst_answer_us[command] = took
        return answer if took <= self.timeout_us else i2c.NOT_ANSWERED

    def i2c_general_call(self, data: bytes) -> None:
        firmware = self.firmware
        if firmware.i2c_general_call(data):
            mode = firmware.mode
            if mode != self._mode:
                self._mode = mode
                self.plant.control_mode_changed()
            firmware.tick(self.plant)


class I2CBus:
    """Actuator boards (address -> :class:`BoardSlot`) and the optional fixture on one bus."""

    __slots__ = ("_devices", "_listeners", "_slots", "fixture")

    def __init__(self, slots: Mapping[int, BoardSlot], fixture: FixtureDevice | None = None) -> None:
        for address, slot in slots.items():
            if slot.firmware.address != address:
                raise ValueError(
                    f"board at bus address {address:#04x} believes it is {slot.firmware.address:#04x}"
                )
        self._slots = dict(sorted(slots.items()))
        self.fixture = fixture
        devices: dict[int, BoardSlot | FixtureDevice] = dict(self._slots)
        if fixture is not None:
            if fixture.address in devices:
                raise ValueError(f"the fixture and a board share address {fixture.address:#04x}")
            devices[fixture.address] = fixture
        self._devices = devices
        self._listeners = tuple(devices.values())

    def transfer(self, address: int, tx: bytes) -> bytes | None:
        """One transaction to ``address``: the device's answer, or None when nobody acknowledges (NACK)."""
        device = self._devices.get(address)
        return None if device is None else device.i2c_transfer(tx)

    def general_call(self, data: bytes) -> None:
        """A general call: every device hears it, boards in address order, then the fixture."""
        for device in self._listeners:
            device.i2c_general_call(data)

    # -- the emulator's view ------------------------------------------------------------------------------
    @property
    def boards(self) -> dict[int, BoardFirmware]:
        """Address -> the board's firmware, ascending."""
        return {address: slot.firmware for address, slot in self._slots.items()}

    @property
    def plants(self) -> dict[int, Plant]:
        """Address -> the board's plant."""
        return {address: slot.plant for address, slot in self._slots.items()}


class BusView:
    """What hangs on a bridge's bus, as the emulator (never the host) sees it; both bridges, the Python and
    the C one, own an :class:`I2CBus` as ``bus`` and share this view of it."""

    bus: I2CBus

    @property
    def boards(self) -> dict[int, BoardFirmware]:
        """Address -> each actuator board's firmware (:attr:`I2CBus.boards`)."""
        return self.bus.boards

    @property
    def plants(self) -> dict[int, Plant]:
        """Address -> each board's plant."""
        return self.bus.plants

    @property
    def fixture(self) -> FixtureDevice | None:
        """The simulation-only fixture on the bus (None: absent)."""
        return self.bus.fixture
