# Soft arm valve controller firmware (ATmega328P: Arduino Uno or Nano) and its simavr harness.
#   make                         build build/valve_controller.elf and .hex
#   make flash PORT=/dev/ttyACM0 flash the board through its bootloader (avrdude)
#   make harness                 build build/valve_harness (needs libsimavr-dev, libelf-dev)
#   BOOTLOADER=optiboot|none     how the reset cause reaches the firmware (docs/rigs.md)
#   TEST_HOOKS=1                 simulation only: a frame that hangs the main loop (never flashed)
# The host link (framing, reset cause, watchdog, USART0) is ../common/hostlink.h and framing.h,
# shared with the coil controller and compiled into this firmware's one source.
MCU = atmega328p
F_CPU = 16000000UL
BUILD ?= build
CC_AVR = avr-gcc
BOOTLOADER ?= optiboot
COMMON = ../common
CFLAGS_AVR = -mmcu=$(MCU) -I$(COMMON) -DF_CPU=$(F_CPU) -DBOOTLOADER_$(shell echo $(BOOTLOADER) | tr a-z A-Z) -Os -std=gnu99 -Wall -Wextra -Werror $(if $(filter 1,$(TEST_HOOKS)),-DTEST_HOOKS)
SIMAVR = $(shell pkg-config --cflags --libs simavr simavrparts 2>/dev/null || echo -I/usr/include/simavr -lsimavr)

all: $(BUILD)/valve_controller.hex

$(BUILD)/valve_controller.elf: valve_controller.c config.h protocol.h $(COMMON)/hostlink.h $(COMMON)/framing.h $(BUILD)/cflags | $(BUILD)
	$(CC_AVR) $(CFLAGS_AVR) -o $@ valve_controller.c

$(BUILD)/valve_controller.hex: $(BUILD)/valve_controller.elf
	avr-objcopy -O ihex -R .eeprom $< $@

harness: $(BUILD)/valve_harness

$(BUILD)/valve_harness: sim/harness.c protocol.h config.h | $(BUILD)
	$(CC) -O2 -std=gnu99 -Wall -Wextra -I. -o $@ sim/harness.c $(SIMAVR) -lelf -lpthread -lutil -lm

# The flags the firmware was built with: a build with other flags (TEST_HOOKS, BOOTLOADER) is
# rebuilt, so `make flash` writes what its own command line asks for, never an earlier test build.
$(BUILD)/cflags: FORCE | $(BUILD)
	@echo '$(CFLAGS_AVR)' | cmp -s - $@ || echo '$(CFLAGS_AVR)' > $@

flash: $(BUILD)/valve_controller.hex
	@test "$(TEST_HOOKS)" != 1 || { echo "refusing to flash a TEST_HOOKS build" >&2; exit 1; }
	avrdude -p m328p -c arduino -P $(PORT) -b 115200 -D -U flash:w:$<:i

$(BUILD):
	mkdir -p $@

clean:
	rm -rf $(BUILD)

.PHONY: all harness flash clean FORCE
FORCE:
