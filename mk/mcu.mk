# mk/mcu.mk - the Cortex-M4F port (hal/mcu) on QEMU's mps2-an386; included by the Makefile
# (it uses OUT, Q, CFLAGS_WARN, FIRMWARE_SRC and STAMP from there).
#
#   make mcu        $(OUT)/mcu/og-firmware.elf (and .map): firmware/*.c in the float build, the
#                   port (hal/mcu) and the test bench (tests/mcu: three simulated drives, the
#                   thesis path)
#   make mcu-run    run it under qemu-system-arm -icount shift=0 and print its JSON line; fails
#                   on a fault, on not reaching the end of the path, or after MCU_TIMEOUT_S
#   make mcu-check  the linked image: no soft-double helper reachable from the servo context
#                   (og_app_cycle, og_app_tick, og_app_rx), no heap; text/data/bss
#   make mcu-test   mcu-run, mcu-check, that mcu-check catches a deliberate double in the cycle,
#                   and the budgets, as "mcu NAME passed failed" lines in $(OUT)/test-results.txt
#                   (fails when one of the first three fails; an exceeded budget is recorded)
#   make mcu-bench  one JSON object of the figures ($(OUT)/mcu/bench.json)
#
# Other images, built by mcu-test and mcu-bench: $(OUT)/mcu-split (link-time wrappers split the
# cycle's instructions by part; each costs ~20 instructions inside its figures), mcu-canary (a
# double added inside the cycle by tests/mcu/profile.c: mcu-check must catch it) and mcu-mdi
# (the MDI front end linked in: the size of the G-code interpreter and planner).
#
# MCU_OPT: -O2 plus complete peeling of small loops (the 3x3 kinematics and dynamics): 28 % fewer
# instructions per cycle than -O2 alone (7128 against 9931 on the path) for 8 kB more text.
# MCU_OPT=-Os is the smallest (41 kB without the bench) and the slowest (10 284).

MCU_CC ?= arm-none-eabi-gcc
MCU_SIZE ?= arm-none-eabi-size
MCU_QEMU ?= qemu-system-arm
MCU_OPT ?= -O2 -fpeel-loops
MCU_TIMEOUT_S ?= 120
MCU_STACK_BUDGET_BYTES ?= 2048
MCU_INSN_BUDGET ?= 10000
MCU_TEXT_BUDGET_BYTES ?= 65536

ifeq ($(FIRMWARE_SRC),)
$(error mk/mcu.mk: include it after FIRMWARE_SRC and CFLAGS_WARN are set)
endif

MCU_OUT := $(OUT)/mcu
MCU_ELF := $(MCU_OUT)/og-firmware.elf
MCU_SPLIT_ELF := $(OUT)/mcu-split/og-firmware.elf
MCU_CANARY_ELF := $(OUT)/mcu-canary/og-firmware.elf
MCU_MDI_ELF := $(OUT)/mcu-mdi/og-firmware.elf
MCU_ARCH := -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard
MCU_CFLAGS := $(MCU_ARCH) $(CFLAGS_WARN) -Wdouble-promotion -fno-math-errno $(MCU_OPT) -g \
	-ffunction-sections -fdata-sections -DOG_REAL_FLOAT -MD -MP -I.
MCU_COMMA := ,
# The bench runs og_app_rx, og_app_tick and og_app_cycle in the servo interrupt (tests/mcu/main.c).
MCU_LDFLAGS := $(MCU_ARCH) -nostartfiles --specs=nano.specs -T hal/mcu/mcu.ld -Wl,--gc-sections \
	$(patsubst %,-Wl$(MCU_COMMA)--wrap=%,og_app_rx og_app_tick og_app_cycle)
MCU_LIBS := -lm -lc -lgcc
MCU_SRC := $(FIRMWARE_SRC) hal/port.c $(wildcard hal/mcu/*.c) tests/mcu/main.c tests/mcu/sim402.c
MCU_WRAP := $(patsubst %,-Wl$(MCU_COMMA)--wrap=%,og_mot_step og_servo_cycle og_cia402_step \
	og_co_send_rpdos og_kin_mgd)
MCU_RESULTS := $(OUT)/test-results.txt
MCU_SETUP := $(if $(STAMP),| $(STAMP))

.PHONY: mcu mcu-run mcu-check mcu-test mcu-bench mcu-force

# $(call mcu_image,DIR,DEFINES,EXTRA_SRC,EXTRA_LDFLAGS): the rules of one image in DIR.
define mcu_image
$(1)/.flags: mcu-force
	@mkdir -p $$(@D)
	@echo '$$(MCU_CFLAGS) $(2) $(4)' | cmp -s - $$@ || echo '$$(MCU_CFLAGS) $(2) $(4)' > $$@

$(1)/%.o: %.c $(1)/.flags $(MCU_SETUP)
	@mkdir -p $$(@D)
	@$$(if $$(Q),echo "  MCU CC  $$@")
	$$(Q)$$(MCU_CC) $$(MCU_CFLAGS) $(2) -c $$< -o $$@

$(1)/og-firmware.elf: $$(patsubst %.c,$(1)/%.o,$$(MCU_SRC) $(3)) hal/mcu/mcu.ld $(1)/.flags
	@$$(if $$(Q),echo "  MCU LD  $$@")
	$$(Q)$$(MCU_CC) $$(MCU_LDFLAGS) $(4) -Wl,-Map=$(1)/og-firmware.map \
		$$(patsubst %.c,$(1)/%.o,$$(MCU_SRC) $(3)) $$(MCU_LIBS) -o $$@
endef

# Without MDI the HAL table has no mdi_request (tests/mcu/main.c): the G-code interpreter and
# planner are not linked in.
$(eval $(call mcu_image,$(MCU_OUT),,,))
$(eval $(call mcu_image,$(OUT)/mcu-split,-DOG_MCU_SPLIT,tests/mcu/profile.c,$(MCU_WRAP)))
$(eval $(call mcu_image,$(OUT)/mcu-canary,-DOG_MCU_SPLIT -DOG_MCU_CANARY_DOUBLE,tests/mcu/profile.c,$(MCU_WRAP)))
$(eval $(call mcu_image,$(OUT)/mcu-mdi,-DOG_MCU_MDI,,))

mcu: $(MCU_ELF)
	$(Q)$(MCU_SIZE) $(MCU_ELF)

mcu-run: $(MCU_ELF)
	$(Q)MCU_QEMU=$(MCU_QEMU) tests/mcu/run-image $(MCU_ELF) $(MCU_TIMEOUT_S) $(MCU_OUT)/run.json

mcu-check: $(MCU_ELF)
	$(Q)tests/mcu/check-image $(MCU_ELF)

# Every step runs and records its line; the target fails after them when one of the first three
# failed.
mcu-test: $(MCU_ELF) $(MCU_CANARY_ELF)
	$(Q)rc=0; \
	MCU_QEMU=$(MCU_QEMU) tests/mcu/run-image $(MCU_ELF) $(MCU_TIMEOUT_S) $(MCU_OUT)/run.json \
		--results $(MCU_RESULTS) || rc=1; \
	tests/mcu/check-image $(MCU_ELF) --results $(MCU_RESULTS) || rc=1; \
	tests/mcu/check-image $(MCU_CANARY_ELF) --expect-via __wrap_og_servo_cycle \
		--results $(MCU_RESULTS) || rc=1; \
	if [ -s $(MCU_OUT)/run.json ]; then \
		tests/mcu/check-image $(MCU_ELF) --budget $(MCU_OUT)/run.json \
		--stack-budget $(MCU_STACK_BUDGET_BYTES) --insn-budget $(MCU_INSN_BUDGET) \
		--text-budget $(MCU_TEXT_BUDGET_BYTES) --results $(MCU_RESULTS); fi; \
	exit $$rc

# Its own run files: mcu-bench and mcu-test may run at once (make -j).
mcu-bench: $(MCU_ELF) $(MCU_SPLIT_ELF) $(MCU_MDI_ELF)
	$(Q)MCU_QEMU=$(MCU_QEMU) tests/mcu/run-image $(MCU_ELF) $(MCU_TIMEOUT_S) \
		$(MCU_OUT)/bench-run.json > /dev/null; \
	MCU_QEMU=$(MCU_QEMU) tests/mcu/run-image $(MCU_SPLIT_ELF) $(MCU_TIMEOUT_S) \
		$(OUT)/mcu-split/bench-run.json > /dev/null; \
	tests/mcu/check-image $(MCU_ELF) --bench $(MCU_OUT)/bench-run.json \
		--split-run $(OUT)/mcu-split/bench-run.json --mdi-image $(MCU_MDI_ELF) \
		| tee $(MCU_OUT)/bench.json
