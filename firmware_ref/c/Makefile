# The C twin of the fixed-point cycle and its vector harness (docs/c_twin.md).
#
#   make -C firmware_ref/c              harness linked from the cycle's objects (-O2), a sanitized one and a
#                                       portable one (-DFXP_PORTABLE: fxp_ops.h without compiler builtins)
#   make -C firmware_ref/c verify [VECTORS=DIR]   the three harnesses against vector case folders
#                                                 (default: the committed set, firmware_ref/vectors/controller)
#   make -C firmware_ref/c ecu          the C ECU program (ecu/: the portable ECU and its Linux platform, main() in
#                                       ladder_ecu_linux.c): build/c/ladder_ecu (-O2) and ladder_ecu_sanitized
#                                       (ASan/UBSan); `ladder ecu --firmware build/c/ladder_ecu` runs it on vcan0
#   make -C firmware_ref/c clean
#
# Builds go to BUILD (default: build/c at the repository root, removed by `make clean` there).
CC = gcc
BUILD ?= ../../build/c
LADDER ?= ../../.venv/bin/ladder
VECTORS ?= ../vectors/controller
STRICT = -std=c99 -Wall -Wextra -Werror -pedantic -Wconversion -Wsign-conversion -Wshadow
SANITIZE = -O1 -g -fsanitize=undefined,address -fno-sanitize-recover=all
GENERATED = ../generated
INCLUDE = -I$(GENERATED)
HEADERS = fxp_ops.h ladder_cycle.h ladder_cycle_private.h $(GENERATED)/ladder_tables.h
#: the C twin of the cycle: what a firmware build compiles (ladder_harness.c includes them)
CYCLE_SOURCES = ladder_cycle.c ladder_state_machine.c
CYCLE_OBJECTS = $(CYCLE_SOURCES:%.c=$(BUILD)/%.o)
#: the C ECU program's translation units, the platform's main() first (tools/hil/firmware.py reads this line)
ECU_SOURCES = ecu/ladder_ecu_linux.c ecu/ladder_ecu_lockstep.c ecu/ladder_ecu_report.c ecu/ladder_ecu.c ladder_cycle.c ladder_state_machine.c ../generated/ladder_dbc.c
ECU_HEADERS = ecu/ladder_ecu.h ecu/ladder_ecu_lockstep.h ecu/ladder_ecu_platform.h ecu/ladder_ecu_report.h $(GENERATED)/ladder_dbc.h $(GENERATED)/ladder_bus.h

.PHONY: all ecu verify clean

all: $(BUILD)/ladder_harness $(BUILD)/ladder_harness_sanitized $(BUILD)/ladder_harness_portable

$(BUILD)/%.o: %.c $(HEADERS)
	mkdir -p $(BUILD)
	$(CC) $(STRICT) $(INCLUDE) -O2 -c $< -o $@

# as a firmware build links its own objects of the cycle
$(BUILD)/ladder_harness: ladder_harness.c $(CYCLE_OBJECTS) $(HEADERS)
	$(CC) $(STRICT) $(INCLUDE) -O2 -DLADDER_HARNESS_LINKED ladder_harness.c $(CYCLE_OBJECTS) -o $@

# one translation unit (the harness includes the cycle's sources), as `ladder vectors --implementation c` builds it
$(BUILD)/ladder_harness_sanitized: ladder_harness.c $(CYCLE_SOURCES) $(HEADERS)
	mkdir -p $(BUILD)
	$(CC) $(STRICT) $(INCLUDE) $(SANITIZE) ladder_harness.c -o $@

$(BUILD)/ladder_harness_portable: ladder_harness.c $(CYCLE_SOURCES) $(HEADERS)
	mkdir -p $(BUILD)
	$(CC) $(STRICT) $(INCLUDE) -O2 -DFXP_PORTABLE ladder_harness.c -o $@

ecu: $(BUILD)/ladder_ecu $(BUILD)/ladder_ecu_sanitized

$(BUILD)/ladder_ecu: $(ECU_SOURCES) $(HEADERS) $(ECU_HEADERS)
	mkdir -p $(BUILD)
	$(CC) $(STRICT) $(INCLUDE) -I. -Iecu -O2 $(ECU_SOURCES) -o $@

$(BUILD)/ladder_ecu_sanitized: $(ECU_SOURCES) $(HEADERS) $(ECU_HEADERS)
	mkdir -p $(BUILD)
	$(CC) $(STRICT) $(INCLUDE) -I. -Iecu $(SANITIZE) $(ECU_SOURCES) -o $@

verify: all
	$(LADDER) vectors verify $(VECTORS) --implementation $(BUILD)/ladder_harness
	$(LADDER) vectors verify $(VECTORS) --implementation $(BUILD)/ladder_harness_sanitized
	$(LADDER) vectors verify $(VECTORS) --implementation $(BUILD)/ladder_harness_portable

clean:
	rm -f $(CYCLE_OBJECTS) $(BUILD)/ladder_harness $(BUILD)/ladder_harness_sanitized \
		$(BUILD)/ladder_harness_portable $(BUILD)/ladder_ecu $(BUILD)/ladder_ecu_sanitized
