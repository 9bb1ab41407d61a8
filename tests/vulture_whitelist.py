"""vulture's whitelist for the dead-code check (tests/test_dead_code.py), reviewed entry by entry.

Every entry is code vulture cannot see used (a protocol's callback, a library that sets attributes, a
field read by name or by position, the public client API) and says who uses it. A new finding fails the
test: remove the code, or add it here with its reason, so dead code does not grow.
"""

# ruff: noqa
# fmt: off

# --- used where vulture cannot see it -------------------------------------------------------------------

exc_type  # unused variable (bench/client/board_client.py:251): the context-manager protocol's __exit__ arguments
tb  # unused variable (bench/client/board_client.py:251): the context-manager protocol's __exit__ arguments
_.should_exit  # unused attribute (bench/dashboard/server.py:107): uvicorn's Server flags, read by uvicorn
_.force_exit  # unused attribute (bench/dashboard/server.py:111): uvicorn's Server flags, read by uvicorn
__getattr__  # unused function (bench/experiments/registers.py:19): a module's lazy attribute hook (PEP 562), called by Python
exc_type  # unused variable (bench/mqtt/sink.py:198): the context-manager protocol's __exit__ arguments
tb  # unused variable (bench/mqtt/sink.py:198): the context-manager protocol's __exit__ arguments
exc_type  # unused variable (bench/store/run_store.py:60): the context-manager protocol's __exit__ arguments
tb  # unused variable (bench/store/run_store.py:60): the context-manager protocol's __exit__ arguments
exc_type  # unused variable (bench/store/writer.py:107): the context-manager protocol's __exit__ arguments
tb  # unused variable (bench/store/writer.py:107): the context-manager protocol's __exit__ arguments
exc_type  # unused variable (bench/sync.py:99): the context-manager protocol's __exit__ arguments
tb  # unused variable (bench/sync.py:99): the context-manager protocol's __exit__ arguments
_.connection_lost  # unused method (bench/transport/asyncio_link.py:30): asyncio's Protocol callback, called by the event loop
exc_info  # unused variable (emulator/app.py:490): the context-manager protocol's __exit__ arguments
_.xonxoff  # unused attribute (emulator/endpoints/rfc2217.py:69): pyserial's rfc2217.PortManager sets or calls it on the line state
_.rtscts  # unused attribute (emulator/endpoints/rfc2217.py:70): pyserial's rfc2217.PortManager sets or calls it on the line state
_.reset_input_buffer  # unused method (emulator/endpoints/rfc2217.py:133): pyserial's rfc2217.PortManager sets or calls it on the line state
_.reset_output_buffer  # unused method (emulator/endpoints/rfc2217.py:136): pyserial's rfc2217.PortManager sets or calls it on the line state
__getattr__  # unused function (protocol/__init__.py:66): a module's lazy attribute hook (PEP 562), called by Python
__dir__  # unused function (protocol/__init__.py:75): a module's lazy attribute hook (PEP 562), called by Python

_.opening_delay_1_s  # unused variable (emulator/plant/physical_params.py:150): a per-chamber field, set by name from a plant parameter file (the table in physical_params.py)
_.opening_delay_2_s  # unused variable (emulator/plant/physical_params.py:154): a per-chamber field, set by name from a plant parameter file (the table in physical_params.py)
_.closing_delay_1_s  # unused variable (emulator/plant/physical_params.py:160): a per-chamber field, set by name from a plant parameter file (the table in physical_params.py)
_.closing_delay_2_s  # unused variable (emulator/plant/physical_params.py:163): a per-chamber field, set by name from a plant parameter file (the table in physical_params.py)
_.c_supply_1_dm3_s_bar  # unused variable (emulator/plant/physical_params.py:169): a per-chamber field, set by name from a plant parameter file (the table in physical_params.py)
_.c_exhaust_1_dm3_s_bar  # unused variable (emulator/plant/physical_params.py:173): a per-chamber field, set by name from a plant parameter file (the table in physical_params.py)
_.c_supply_2_dm3_s_bar  # unused variable (emulator/plant/physical_params.py:176): a per-chamber field, set by name from a plant parameter file (the table in physical_params.py)
_.c_exhaust_2_dm3_s_bar  # unused variable (emulator/plant/physical_params.py:179): a per-chamber field, set by name from a plant parameter file (the table in physical_params.py)
_.line_conductance_1_dm3_s_bar  # unused variable (emulator/plant/physical_params.py:233): a per-chamber field, set by name from a plant parameter file (the table in physical_params.py)
_.line_conductance_2_dm3_s_bar  # unused variable (emulator/plant/physical_params.py:235): a per-chamber field, set by name from a plant parameter file (the table in physical_params.py)
_.line_volume_1_cm3  # unused variable (emulator/plant/physical_params.py:237): a per-chamber field, set by name from a plant parameter file (the table in physical_params.py)
_.line_volume_2_cm3  # unused variable (emulator/plant/physical_params.py:239): a per-chamber field, set by name from a plant parameter file (the table in physical_params.py)
_.port_conductance_1_dm3_s_bar  # unused variable (emulator/plant/physical_params.py:241): a per-chamber field, set by name from a plant parameter file (the table in physical_params.py)
_.port_conductance_2_dm3_s_bar  # unused variable (emulator/plant/physical_params.py:243): a per-chamber field, set by name from a plant parameter file (the table in physical_params.py)

samples_received  # a field of TelemetryStats, the public client API's counters (client.telemetry_stats(), bench/client/fanout.py)
consumer_dropped  # a field of TelemetryStats, the public client API's counters (client.telemetry_stats(), bench/client/fanout.py)
tick_restarts  # a field of TelemetryStats, the public client API's counters (client.telemetry_stats(), bench/client/fanout.py)
writes_answered  # a field of RequestStats, summed by name into the campaign's link summary (bench/campaign/runner.py: dataclasses.fields)
writes_unanswered  # a field of RequestStats, summed by name into the campaign's link summary (bench/campaign/runner.py: dataclasses.fields)
_.writes_answered  # a field of RequestStats, summed by name into the campaign's link summary (bench/campaign/runner.py: dataclasses.fields)
_.writes_unanswered  # a field of RequestStats, summed by name into the campaign's link summary (bench/campaign/runner.py: dataclasses.fields)

_.sync_write_raw  # the public client API (bench.client.BoardClient): sync_write in raw register values, as write_raw is to write
_.set_supply_kpa  # the public client API (bench.client.BoardClient): the fixture's SUPPLY_KPA, beside set_payload_kg and set_clamped
_.decoder_stats  # the public client API (bench.client.BoardClient): the link decoder's counters for a program's diagnostics
TIMEOUT  # one of the answer codes firmware/tools/simavr_board.c returns (the set mirrors the C enum)
total_cycles  # a field of the simavr measurement record, parsed from simavr_cycles.c's output line
elapsed_s  # a field of the emulator speed measurement's result (emulator/speed.py SpeedResult), printed whole
ticks_per_s  # a field of the emulator speed measurement's result (emulator/speed.py SpeedResult), printed whole

_.capture_signals  # uvicorn.Server's hook, overridden so the embedded server installs no signal handlers (called by uvicorn's serve)

StribeckFriction  # a friction model chosen by name in a plant file (friction.model = "stribeck"), found through @register
_.valve_lifts  # the plant's state, read by name where the two plant implementations are compared (tests/plant/test_cplant_equivalence.py)
_.opening_threshold_pwm  # read by scripts/doc_figures.py for docs/plant.md's opening thresholds
phase_s  # a field of the PWM generator's state (a NamedTuple built and unpacked by position in emulator/plant/valves.py)
latched_s  # a field of the PWM generator's state (a NamedTuple built and unpacked by position in emulator/plant/valves.py)
