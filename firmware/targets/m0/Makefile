# The Cortex-M0+ images, for an STM32G031 (a NUCLEO-G031K8):
#
#   make -C firmware/targets/m0                        # build/actuator.bin and build/bridge.bin (and .elf)
#   make -C firmware/targets/m0 flash-actuator         # through the Nucleo's ST-LINK (st-flash)
#
# Also the measurement images `tick` and `codec` (docs/firmware.md, "Target builds and budgets"), built by
# emulator/cfirmware/images.py through this file. No emulator for this core is installed here: the images
# are built and sized, not run.

HERE := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))
FIRMWARE := $(abspath $(HERE)/../..)
OUT ?= build
OUT := $(abspath $(OUT))
GEN ?= $(OUT)/generated
GEN := $(abspath $(GEN))
PYTHON ?= python3
CC := arm-none-eabi-gcc
OBJCOPY := arm-none-eabi-objcopy
SIZE := arm-none-eabi-size
BRIDGE_BOARDS ?= 4
STFLASH ?= st-flash

WARNINGS := -std=c99 -Wall -Wextra -Werror -pedantic
CFLAGS := -mcpu=cortex-m0plus -mthumb $(WARNINGS) -Os -ffunction-sections -fdata-sections -fstack-usage \
	-I$(FIRMWARE)/include -I$(GEN) -I$(HERE)
LDFLAGS := -mcpu=cortex-m0plus -mthumb -nostartfiles -T$(HERE)/link.ld -Wl,--gc-sections

CORE := $(wildcard $(FIRMWARE)/src/*.c) $(GEN)/pneumo_tables.c
GENERATED := $(GEN)/pneumo_protocol.h $(GEN)/pneumo_tables.h $(GEN)/pneumo_tables.c

actuator_SOURCES := $(CORE) $(FIRMWARE)/app/pn_actuator.c $(HERE)/startup.c $(HERE)/hal_m0_core.c \
	$(HERE)/hal_m0_actuator.c $(HERE)/hal_m0_i2c_slave.c $(HERE)/actuator_main.c
actuator_DEFINES := -DPN_M0_ACTUATOR -DPN_FIRMWARE_TARGET=PNEUMO_TARGET_M0
bridge_SOURCES := $(CORE) $(FIRMWARE)/app/pn_bridge.c $(FIRMWARE)/app/pn_bridge_loop.c $(HERE)/startup.c \
	$(HERE)/hal_m0_core.c $(HERE)/hal_m0_bridge.c $(HERE)/bridge_main.c
bridge_DEFINES := -DPN_M0_BRIDGE -DPN_BRIDGE_MAX_BOARDS=$(BRIDGE_BOARDS)
tick_SOURCES := $(CORE) $(FIRMWARE)/targets/tick_main.c $(HERE)/startup.c
codec_SOURCES := $(CORE) $(FIRMWARE)/targets/bench_main.c $(HERE)/startup.c

IMAGES := actuator bridge
.PHONY: all measure clean flash-actuator flash-bridge
all: $(IMAGES:%=$(OUT)/%.bin)
	@$(SIZE) $(IMAGES:%=$(OUT)/%.elf)
measure: $(OUT)/tick.elf $(OUT)/codec.elf

$(GEN):
	mkdir -p $@
$(GEN)/pneumo_protocol.h: | $(GEN)
	cd $(FIRMWARE)/.. && $(PYTHON) -m protocol.export c-header > $(abspath $@)
$(GEN)/pneumo_tables.h $(GEN)/pneumo_tables.c &: | $(GEN)
	cd $(FIRMWARE)/.. && $(PYTHON) -m protocol.export c-tables --out $(abspath $(GEN))

define image
$(OUT)/$(1).elf: $(GENERATED) $($(1)_SOURCES) $(HERE)/link.ld $(wildcard $(FIRMWARE)/include/*.h $(HERE)/*.h)
	@mkdir -p $(OUT)/$(1)
	cd $(OUT)/$(1) && for source in $($(1)_SOURCES); do \
		$(CC) $(CFLAGS) $($(1)_DEFINES) -c $$$$source -o $$$$(basename $$$$source .c).o || exit 1; done
	$(CC) $(LDFLAGS) -o $$@ $(OUT)/$(1)/*.o
endef
$(foreach name,actuator bridge tick codec,$(eval $(call image,$(name))))

$(OUT)/%.bin: $(OUT)/%.elf
	$(OBJCOPY) -O binary $< $@

flash-actuator: $(OUT)/actuator.bin
	$(STFLASH) write $< 0x08000000
flash-bridge: $(OUT)/bridge.bin
	$(STFLASH) write $< 0x08000000

clean:
	rm -rf $(OUT)
