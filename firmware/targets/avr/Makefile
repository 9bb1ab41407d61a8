# The ATmega328P images (an Arduino Uno, or a bare chip at 16 MHz):
#
#   make -C firmware/targets/avr                       # build/actuator.hex and build/bridge.hex (and .elf)
#   make -C firmware/targets/avr flash-actuator PORT=/dev/ttyACM0
#   make -C firmware/targets/avr flash-bridge PORT=/dev/ttyACM0
#   make -C firmware/targets/avr BRIDGE_BOARDS=6      # a bridge that keeps 6 boards (default 4)
#
# Also the two measurement images of the budgets (docs/firmware.md, "Target builds and budgets"): `tick`
# (a full gain-bank write handled, then the control tick in every mode) and `codec` (a full frame in, a
# full reply out), run in simavr by emulator/cfirmware/targets.py, which builds every image through this
# file (OUT and GEN given), so the flags below are the only ones.
#
# The generated headers come from the protocol package (python3 -m protocol.export), rendered into GEN.

HERE := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))
FIRMWARE := $(abspath $(HERE)/../..)
OUT ?= build
OUT := $(abspath $(OUT))
GEN ?= $(OUT)/generated
GEN := $(abspath $(GEN))
PYTHON ?= python3
CC := avr-gcc
OBJCOPY := avr-objcopy
SIZE := avr-size
MCU := atmega328p
F_CPU := 16000000UL
BRIDGE_BOARDS ?= 4
PORT ?= /dev/ttyACM0
AVRDUDE ?= avrdude -p m328p -c arduino -P $(PORT) -b 115200

WARNINGS := -std=c99 -Wall -Wextra -Werror -pedantic
# -mcall-prologues shares the register saves of every function (2 KB of flash for a few cycles per call);
# -mrelax turns calls and jumps within reach into their 2-byte forms and -mstrict-X keeps X out of
# offset addressing (together 654 B less); the 64-bit arithmetic of the PFC states is most of what is left
# (docs/firmware.md, "Target builds and budgets"). LTO is not used: -fstack-usage gives no per-function
# frames under it, and the worst-stack bound needs them.
CFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) $(WARNINGS) -Os -mcall-prologues -mrelax -mstrict-X -ffunction-sections \
	-fdata-sections -fstack-usage -I$(FIRMWARE)/include -I$(GEN) -I$(HERE)
LDFLAGS := -mmcu=$(MCU) -mrelax -Wl,--gc-sections

CORE := $(wildcard $(FIRMWARE)/src/*.c) $(GEN)/pneumo_tables.c
GENERATED := $(GEN)/pneumo_protocol.h $(GEN)/pneumo_tables.h $(GEN)/pneumo_tables.c
HAL := $(HERE)/hal_avr_core.c

actuator_SOURCES := $(CORE) $(FIRMWARE)/app/pn_actuator.c $(HAL) $(HERE)/hal_avr_actuator.c \
	$(HERE)/hal_avr_twi_slave.c $(HERE)/actuator_main.c
actuator_DEFINES := -DPN_AVR_ACTUATOR -DPN_FIRMWARE_TARGET=PNEUMO_TARGET_AVR
bridge_SOURCES := $(CORE) $(FIRMWARE)/app/pn_bridge.c $(FIRMWARE)/app/pn_bridge_loop.c $(HAL) \
	$(HERE)/hal_avr_bridge.c $(HERE)/bridge_main.c
bridge_DEFINES := -DPN_AVR_BRIDGE -DPN_BRIDGE_MAX_BOARDS=$(BRIDGE_BOARDS)
tick_SOURCES := $(CORE) $(FIRMWARE)/targets/tick_main.c
codec_SOURCES := $(CORE) $(FIRMWARE)/targets/bench_main.c

IMAGES := actuator bridge
.PHONY: all images measure clean flash-actuator flash-bridge
all: $(IMAGES:%=$(OUT)/%.hex)
	@$(SIZE) $(IMAGES:%=$(OUT)/%.elf)
measure: $(OUT)/tick.elf $(OUT)/codec.elf

$(GEN):
	mkdir -p $@
$(GEN)/pneumo_protocol.h: | $(GEN)
	cd $(FIRMWARE)/.. && $(PYTHON) -m protocol.export c-header > $(abspath $@)
$(GEN)/pneumo_tables.h $(GEN)/pneumo_tables.c &: | $(GEN)
	cd $(FIRMWARE)/.. && $(PYTHON) -m protocol.export c-tables --out $(abspath $(GEN))

# one object folder per image: the same source compiles with the image's own defines
define image
$(OUT)/$(1).elf: $(GENERATED) $($(1)_SOURCES) $(wildcard $(FIRMWARE)/include/*.h $(HERE)/*.h)
	@mkdir -p $(OUT)/$(1)
	cd $(OUT)/$(1) && for source in $($(1)_SOURCES); do \
		$(CC) $(CFLAGS) $($(1)_DEFINES) -c $$$$source -o $$$$(basename $$$$source .c).o || exit 1; done
	$(CC) $(LDFLAGS) -o $$@ $(OUT)/$(1)/*.o
endef
$(foreach name,actuator bridge tick codec,$(eval $(call image,$(name))))

$(OUT)/%.hex: $(OUT)/%.elf
	$(OBJCOPY) -O ihex -R .eeprom $< $@

flash-actuator: $(OUT)/actuator.hex
	$(AVRDUDE) -U flash:w:$<:i
flash-bridge: $(OUT)/bridge.hex
	$(AVRDUDE) -U flash:w:$<:i

clean:
	rm -rf $(OUT)
