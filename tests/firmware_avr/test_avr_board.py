"""The ATmega328P actuator image in the loop (``AvrBoard``, simavr): the board the Python and C firmware
are, byte for byte, through its own pins and its TWI."""

from __future__ import annotations

import pytest

from emulator.bus.bridge import Bridge
from emulator.bus.i2cbus import BoardSlot, I2CBus
from emulator.cfirmware import oracle
from emulator.cfirmware.avr import AvrBoard
from emulator.cfirmware.board import CBoard
from emulator.cfirmware.bridge import CBridge
from emulator.cfirmware.simavr import CYCLES_PER_US, Status
from emulator.firmware.board import Board
from emulator.plant import make_plant
from protocol import i2c
from protocol.codec import decode_body, encode_body
from protocol.constants import DeviceKind, Mode
from protocol.messages import IdentifyRequest, ReadReply, ReadRequest, WriteReply, WriteRequest
from protocol.registers import REGISTER_TABLES, by_name
from tests.firmware_avr.timing import BANK as BANK_NAMES
from tests.firmware_avr.timing import gain_bank_write

AVR = oracle.Firmware("AVR", AvrBoard, CBridge)


def _forward(board: object, request: object) -> object:
    answer = board.i2c_transfer(i2c.forward(encode_body(request)))  # type: ignore[attr-defined]
    return decode_body(i2c.answer_data(answer))


@pytest.fixture(scope="module")
def boards() -> tuple[AvrBoard, Board]:
    avr, python = AvrBoard(0x12), Board(0x12)
    for board in (avr, python):
        board.observe(make_plant("nonlinear", None, seed=4))
    return avr, python


def test_it_announces_the_emulated_board_identity(boards: tuple[AvrBoard, Board]) -> None:
    avr, python = boards
    assert _forward(avr, IdentifyRequest(0x12, 9)) == _forward(python, IdentifyRequest(0x12, 9))


def test_every_register_reads_as_on_the_python_board(boards: tuple[AvrBoard, Board]) -> None:
    avr, python = boards
    # all but the two that say which firmware answers (FIRMWARE_TARGET, FIRMWARE_BUILD): they differ by design
    readable = [
        r.address
        for r in REGISTER_TABLES[DeviceKind.ACTUATOR]
        if r.readable and r.name not in ("FIRMWARE_TARGET", "FIRMWARE_BUILD")
    ]
    for start in range(0, len(readable), 11):
        request = ReadRequest(0x12, 3, tuple(readable[start : start + 11]))
        got, want = _forward(avr, request), _forward(python, request)
        assert isinstance(got, ReadReply)
        assert got == want
    assert avr.mode == python.mode == 0 and avr.faults == 0


def test_the_image_runs_the_paper_scenario_as_the_host_build_does() -> None:
    # the same C core on two targets, each on its own plant of the same seed: every frame and duty equal
    # without the store's phases: the image's EEPROM takes a tick per byte to save, the host build's memory
    # none (tests/firmware/test_fw_nvstore.py holds the two stores' bytes)
    scenario = oracle.paper_scenario(ticks_per_phase=120, law=1, store=False)
    c = oracle.closed_loop_run(oracle.C, scenario, seed=2)
    avr = oracle.closed_loop_run(AVR, scenario, seed=2)
    for tick in range(scenario.ticks):
        assert avr.duties[0x10][tick] == c.duties[0x10][tick], f"duty at tick {tick}"
        assert avr.frames[tick] == c.frames[tick], f"frames at tick {tick}"
    assert sum(abs(d) for d in c.duties[0x10]) > 0


@pytest.mark.parametrize("bridge_type", [Bridge, CBridge], ids=["python-bridge", "c-bridge"])
def test_a_gain_bank_write_through_the_bridge_works_on_hardware_timing(bridge_type: type) -> None:
    bridge = bridge_type(I2CBus({0x10: BoardSlot(AvrBoard(0x10), make_plant("nonlinear", None, seed=1))}))
    reply, took_us, answered = gain_bank_write(bridge)
    assert reply == "WriteReply"
    assert 1000 < took_us < i2c.ANSWER_TIMEOUT_US  # the old 1 ms timeout would have failed it
    assert answered


@pytest.mark.parametrize("bridge_type", [Bridge, CBridge], ids=["python-bridge", "c-bridge"])
def test_a_master_that_gives_up_first_gets_bus_timeout(bridge_type: type) -> None:
    slot = BoardSlot(AvrBoard(0x10), make_plant("nonlinear", None, seed=1))
    reply, took_us, answered = gain_bank_write(bridge_type(I2CBus({0x10: slot})), timeout_us=1000)
    assert reply == "ErrorReply BUS_TIMEOUT"
    assert took_us > 1000
    assert answered  # the board applied the write all the same: only its answer was late


@pytest.mark.parametrize("board_type", [Board, CBoard], ids=["python-board", "c-board"])
def test_a_host_board_answers_in_the_time_it_is_given(board_type: type) -> None:
    for answer_us, expected in ((0, "WriteReply"), (4_000, "WriteReply"), (i2c.ANSWER_TIMEOUT_US + 1, None)):
        slot = BoardSlot(board_type(0x10), make_plant("nonlinear", None, seed=1), answer_us=answer_us)
        reply, took_us, answered = gain_bank_write(CBridge(I2CBus({0x10: slot})))
        assert took_us == answer_us
        assert reply == (expected or "ErrorReply BUS_TIMEOUT")
        assert answered


def test_a_law_change_decodes_no_bank_in_the_write() -> None:
    # a write of CONTROL_LAW with bank rows changes the state gain of every bank: the board decodes only
    # the running mode's bank, at the tick that first needs it, so the write answers as fast as a write of
    # bank rows alone (decoding the three banks took it to 8.4 ms), and the law holds from that tick
    board = AvrBoard(0x10)
    board.observe(make_plant("nonlinear", None, seed=1))
    bank = tuple((by_name(n).address, board.read_raw(by_name(n).address)) for n in BANK_NAMES)
    assert isinstance(_forward(board, WriteRequest(0x10, 3, bank)), WriteReply)
    bank_us = board.answer_us
    names = ("CONTROL_LAW", "POSITION_A1", "POSITION_A2", "POSITION_A3", "POSITION_C1", "POSITION_C2",
             "POSITION_C3", "POSITION_KC1", "POSITION_KC2", "POSITION_KC3", "POSITION_PC")  # fmt: skip
    pairs = tuple((by_name(n).address, board.read_raw(by_name(n).address)) for n in names)
    pairs = ((pairs[0][0], 1 - pairs[0][1]), *pairs[1:])
    reply = _forward(board, WriteRequest(0x10, 4, pairs))
    assert isinstance(reply, WriteReply), reply
    assert board.answer_us <= bank_us * 1.1, (board.answer_us, bank_us)
    assert board.read_raw(by_name("CONTROL_LAW").address) == pairs[0][1]


def test_a_board_whose_ring_is_full_is_nacked_until_it_has_room() -> None:
    # general calls while a gain-bank write is handled fill the general calls' ring (two of them); the board
    # stops acknowledging and the master retries until the main loop, done with the write, has taken one
    # (NACK and retry), nothing is lost
    board = AvrBoard(0x10)
    board.observe(make_plant("nonlinear", None, seed=1))
    sim = board._sim
    poll, timeout = i2c.POLL_US * CYCLES_PER_US, i2c.ANSWER_TIMEOUT_US * CYCLES_PER_US
    bank = tuple((by_name(n).address, board.read_raw(by_name(n).address)) for n in BANK_NAMES)
    write = i2c.forward(encode_body(WriteRequest(0x10, 5, bank)))
    assert sim.write_transaction(0x10, write, poll, timeout) is Status.ACK
    sim.run(2_000)  # the main loop has taken the write and is checking it
    waits = []
    for k in range(12):
        call = i2c.lateness_call(100 + k, 200 + k, False)
        start = sim.cycle
        assert sim.write_transaction(0, call, poll, timeout) is Status.ACK
        waits.append(sim.cycle - start)
    status, answer, _ = sim.read_answer(0x10, poll, timeout)
    assert status is Status.ACK and isinstance(decode_body(i2c.answer_data(answer)), WriteReply)
    # the first calls went straight into the ring (their bytes on the bus, about 5,000 cycles each); then
    # one waited for room, the board NACKing every address while it handled the write
    assert max(waits) > 10 * poll and max(waits) > 5 * min(waits)
    assert waits.index(max(waits)) > 0
    sim.run_until_sleep(10**6)
    assert board.read_raw(by_name("LAST_TICK_LATENESS_US").address) == 111  # every call, in order
    assert board.read_raw(by_name("MAX_TICK_LATENESS_US").address) == 211


@pytest.mark.parametrize("call_first", [True, False], ids=["call-then-write", "write-then-call"])
def test_a_general_call_and_the_write_in_flight_keep_their_order(call_first: bool) -> None:
    # while the main loop runs a control period, a LATENESS general call and a read of the register it sets
    # arrive: the read waits in the one buffer of the write in flight, the call in the calls' ring, and the
    # main loop takes them in the order they came (the writes' count modulo 2 orders them)
    board = AvrBoard(0x10)
    board.observe(make_plant("nonlinear", None, seed=1))
    sim = board._sim
    poll, timeout = i2c.POLL_US * CYCLES_PER_US, i2c.ANSWER_TIMEOUT_US * CYCLES_PER_US
    lateness = by_name("LAST_TICK_LATENESS_US").address
    before = board.read_raw(lateness)
    mode = by_name("MODE").address
    position = i2c.pack_pairs(i2c.Command.APPLY, DeviceKind.ACTUATOR, [(mode, Mode.POSITION)])
    assert board.i2c_transfer(position) == bytes([2, 0, 0xFF])
    read = i2c.forward(encode_body(ReadRequest(0x10, 7, (lateness,))))
    call = i2c.lateness_call(before + 4321, before + 4321, False)
    assert sim.write_transaction(0, i2c.TICK_CALL, poll, timeout) is Status.ACK  # the mode's entry period
    for address, tx in ((0, call), (0x10, read)) if call_first else ((0x10, read), (0, call)):
        assert sim.write_transaction(address, tx, poll, timeout) is Status.ACK
    status, answer, queued = sim.read_answer(0x10, poll, timeout)
    assert status is Status.ACK
    reply = decode_body(i2c.answer_data(answer))
    assert isinstance(reply, ReadReply)
    assert reply.values[0].value == (before + 4321 if call_first else before)
    sim.run_until_sleep(10**6)
    assert board.read_raw(lateness) == before + 4321
    # both had to wait for the period (else any order would do): the read took far longer than on its own
    assert sim.write_transaction(0x10, read, poll, timeout) is Status.ACK
    alone = sim.read_answer(0x10, poll, timeout)[2]
    assert queued > alone + 20_000, (queued, alone)
