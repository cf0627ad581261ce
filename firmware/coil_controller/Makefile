# Coil controller firmware (Arduino Mega 2560) and its simavr harness for hardware-in-the-loop tests.
#   make                         build build/coil_controller.elf and .hex
#   make flash PORT=/dev/ttyACM0 flash the board through its bootloader (avrdude)
#   make harness                 build build/coil_harness (needs libsimavr-dev, libelf-dev)
#   BOOTLOADER=stk500v2|optiboot|none   how the reset cause reaches the firmware (docs/rigs.md)
#   TEST_HOOKS=1                 simulation only: a frame that hangs the main loop (never flashed)
# The host link (framing, reset cause, watchdog, USART0) is ../common/hostlink.h and framing.h,
# shared with the valve controller and compiled into this firmware's one source.
MCU = atmega2560
F_CPU = 16000000UL
BUILD ?= build
CC_AVR = avr-gcc
BOOTLOADER ?= stk500v2
COMMON = ../common
CFLAGS_AVR = -mmcu=$(MCU) -I$(COMMON) -DF_CPU=$(F_CPU) -DBOOTLOADER_$(shell echo $(BOOTLOADER) | tr a-z A-Z) -Os -std=gnu99 -Wall -Wextra -Werror $(if $(filter 1,$(TEST_HOOKS)),-DTEST_HOOKS)
SIMAVR = $(shell pkg-config --cflags --libs simavr simavrparts 2>/dev/null || echo -I/usr/include/simavr -lsimavr)

all: $(BUILD)/coil_controller.hex

$(BUILD)/coil_controller.elf: coil_controller.c config.h protocol.h $(COMMON)/hostlink.h $(COMMON)/framing.h $(BUILD)/cflags | $(BUILD)
	$(CC_AVR) $(CFLAGS_AVR) -o $@ coil_controller.c -lm

$(BUILD)/coil_controller.hex: $(BUILD)/coil_controller.elf
	avr-objcopy -O ihex -R .eeprom $< $@

harness: $(BUILD)/coil_harness

$(BUILD)/coil_harness: sim/harness.c protocol.h config.h | $(BUILD)
	$(CC) -O2 -std=gnu99 -Wall -Wextra -I. -o $@ sim/harness.c $(SIMAVR) -lelf -lpthread -lutil

# The flags the firmware was built with: a build with other flags (TEST_HOOKS, BOOTLOADER) is
# rebuilt, so `make flash` writes what its own command line asks for, never an earlier test build.
$(BUILD)/cflags: FORCE | $(BUILD)
	@echo '$(CFLAGS_AVR)' | cmp -s - $@ || echo '$(CFLAGS_AVR)' > $@

flash: $(BUILD)/coil_controller.hex
	@test "$(TEST_HOOKS)" != 1 || { echo "refusing to flash a TEST_HOOKS build" >&2; exit 1; }
	avrdude -p m2560 -c wiring -P $(PORT) -b 115200 -D -U flash:w:$<:i

$(BUILD):
	mkdir -p $@

clean:
	rm -rf $(BUILD)

.PHONY: all harness flash clean FORCE
FORCE:
