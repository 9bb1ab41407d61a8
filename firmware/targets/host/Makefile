# The host build: the firmware as a shared library the emulator loads through ctypes (--firmware c, and
# the C bridge of --firmware avr), with the host HAL of this folder:
#
#   make -C firmware/targets/host                      # build/libpneumo_fw.so
#
# emulator/cfirmware/build.py builds it through this file too (OUT, GEN, CC and EXTRA_CFLAGS given: the
# sanitized build adds -fsanitize=address,undefined), so these flags are the only ones.

HERE := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))
FIRMWARE := $(abspath $(HERE)/../..)
OUT ?= build
OUT := $(abspath $(OUT))
GEN ?= $(OUT)/generated
GEN := $(abspath $(GEN))
PYTHON ?= python3
CC ?= cc
EXTRA_CFLAGS ?=

CFLAGS := -std=c99 -Wall -Wextra -Werror -pedantic -O2 -fPIC -shared $(EXTRA_CFLAGS) \
	-I$(FIRMWARE)/include -I$(GEN)
SOURCES := $(wildcard $(FIRMWARE)/src/*.c) $(GEN)/pneumo_tables.c $(wildcard $(HERE)/*.c) \
	$(wildcard $(FIRMWARE)/app/*.c)
GENERATED := $(GEN)/pneumo_protocol.h $(GEN)/pneumo_tables.h $(GEN)/pneumo_tables.c

.PHONY: all clean
all: $(OUT)/libpneumo_fw.so

$(GEN):
	mkdir -p $@
$(GEN)/pneumo_protocol.h: | $(GEN)
	cd $(FIRMWARE)/.. && $(PYTHON) -m protocol.export c-header > $(abspath $@)
$(GEN)/pneumo_tables.h $(GEN)/pneumo_tables.c &: | $(GEN)
	cd $(FIRMWARE)/.. && $(PYTHON) -m protocol.export c-tables --out $(abspath $(GEN))

$(OUT)/libpneumo_fw.so: $(GENERATED) $(SOURCES) $(wildcard $(FIRMWARE)/include/*.h)
	@mkdir -p $(OUT)
	$(CC) $(CFLAGS) -o $@ $(SOURCES)

clean:
	rm -rf $(OUT)
