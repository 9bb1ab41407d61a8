"""The emulated actuator board's firmware: register file, control modes, safety, and one tick per Ts.

Plain synchronous, deterministic code (no asyncio, no wall clock, no I/O), written as the PSoC firmware
would be, so that a C99 port can mirror it module for module: fixed state built at power-up, nothing
allocated per tick, and a tick that takes the encoder count and the force ADC count and returns the signed
PWM duty (:meth:`emulator.firmware.board.Board.fw_tick`; the I/O layer calls ``Board.tick(plant)``).

Modules, from the host request down to the valves:

- ``board``: one board - host requests, the mode machine, the tick, power-up ``reset()``;
- ``registers``: the register file (raw integers from ``protocol.register_map``, the table's checks, the
  identity block);
- ``rules``: what a write is refused for beyond access and range, one function per rule;
- ``settings``: ``BoardSettings``, the registers decoded once per accepted write - and the recipe for
  adding a register;
- ``modes``: one object per control mode (idle, open loop, position, force, compliance, excitation), each
  with a bumpless ``enter`` and a ``duty``;
- ``fixed``, ``pfc_fixed``: the firmware's fixed-point arithmetic and the PFC-O in it, the same integers
  the C99 core computes (``pfc``: the same laws in floats, for the ``ideal_io`` verification board);
- ``compliance``, ``excitation``, ``actuation``: the laws and signals the modes use (eq (41)-(42), PRBS and
  square wave, the valve maps and rounding);
- ``safety``: watchdog, force and soft limits, sensor plausibility, stall detection;
- ``store``: the non-volatile memory and its save, restore and erase (``protocol/nvstore.py``'s image).
"""
