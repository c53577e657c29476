# mk/mcu.mk - the Cortex-M4F port (hal/mcu) on QEMU's mps2-an386; included by the Makefile
# (it uses OUT, Q, CFLAGS_WARN, FIRMWARE_SRC and STAMP from there).
#
#   make mcu        $(OUT)/mcu/og-firmware.elf (and .map): firmware/*.c in the float build, the
#                   port, and the test bench of tests/mcu (three simulated drives, the thesis path)
#   make mcu-run    run it under qemu-system-arm -icount shift=0: its JSON line; fails on a fault,
#                   on not reaching the end of the path, or after MCU_TIMEOUT_S
#   make mcu-check  the linked image: no soft-double helper reachable from the servo context
#                   (og_app_cycle, og_app_tick, og_app_rx), no heap; text/data/bss
#   make mcu-test   mcu-run, mcu-check, and that mcu-check catches a deliberate double in the
#                   cycle, recorded as "mcu NAME passed failed" in $(OUT)/test-results.txt
#   make mcu-bench  one JSON object: instructions per cycle, stack, text/data/bss, helpers
#   MCU_SPLIT=0     without the link-time wrappers that split the cycle's instructions by part
#                   (each wrapper costs ~20 instructions inside the figures)
#
# Also built by mcu-test / mcu-bench: $(OUT)/mcu-canary (a double added inside the cycle by
# tests/mcu/profile.c: mcu-check must fail on it) and $(OUT)/mcu-mdi (the MDI front end linked:
# the size of the G-code interpreter and planner).

MCU_CC ?= arm-none-eabi-gcc
MCU_SIZE ?= arm-none-eabi-size
MCU_QEMU ?= qemu-system-arm
MCU_OPT ?= -O2
MCU_SPLIT ?= 1
MCU_TIMEOUT_S ?= 300
MCU_STACK_BUDGET_BYTES ?= 2048
MCU_INSN_BUDGET ?= 10000
MCU_TEXT_BUDGET_BYTES ?= 65536

MCU_OUT := $(OUT)/mcu
MCU_ELF := $(MCU_OUT)/og-firmware.elf
MCU_ARCH := -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard
MCU_CFLAGS := $(MCU_ARCH) $(CFLAGS_WARN) -Wdouble-promotion -fno-math-errno $(MCU_OPT) -g \
	-ffunction-sections -fdata-sections -DOG_REAL_FLOAT -MD -MP -I.
MCU_WRAP := og_mot_step og_servo_cycle og_cia402_step og_co_send_rpdos og_kin_mgd
MCU_WRAP_LDFLAGS := $(MCU_WRAP:%=-Wl,--wrap=%)
MCU_LDFLAGS := $(MCU_ARCH) -nostartfiles --specs=nano.specs -T hal/mcu/mcu.ld -Wl,--gc-sections
MCU_LIBS := -lm -lc -lgcc
MCU_SRC := $(FIRMWARE_SRC) $(wildcard hal/mcu/*.c) tests/mcu/main.c tests/mcu/sim402.c
MCU_SPLIT_DEFS := $(if $(filter 1,$(MCU_SPLIT)),-DOG_MCU_SPLIT)
MCU_SPLIT_SRC := $(if $(filter 1,$(MCU_SPLIT)),tests/mcu/profile.c)
MCU_SPLIT_LD := $(if $(filter 1,$(MCU_SPLIT)),$(MCU_WRAP_LDFLAGS))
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

$(eval $(call mcu_image,$(MCU_OUT),$(MCU_SPLIT_DEFS),$(MCU_SPLIT_SRC),$(MCU_SPLIT_LD)))
$(eval $(call mcu_image,$(OUT)/mcu-canary,-DOG_MCU_SPLIT -DOG_MCU_CANARY_DOUBLE,tests/mcu/profile.c,$(MCU_WRAP_LDFLAGS)))
$(eval $(call mcu_image,$(OUT)/mcu-mdi,-DOG_MCU_MDI,,))

mcu: $(MCU_ELF)
	$(Q)$(MCU_SIZE) $(MCU_ELF)

mcu-run: $(MCU_ELF)
	$(Q)MCU_QEMU=$(MCU_QEMU) tests/mcu/run-image $(MCU_ELF) $(MCU_TIMEOUT_S) $(MCU_OUT)/run.json

mcu-check: $(MCU_ELF)
	$(Q)tests/mcu/check-image $(MCU_ELF)

# Each step records its own line; a failing step fails the target after all have run.
mcu-test: $(MCU_ELF) $(OUT)/mcu-canary/og-firmware.elf
	@rc=0; \
	MCU_QEMU=$(MCU_QEMU) tests/mcu/run-image $(MCU_ELF) $(MCU_TIMEOUT_S) $(MCU_OUT)/run.json \
		--results $(MCU_RESULTS) || rc=1; \
	tests/mcu/check-image $(MCU_ELF) --results $(MCU_RESULTS) || rc=1; \
	tests/mcu/check-image $(OUT)/mcu-canary/og-firmware.elf --expect-helpers \
		--results $(MCU_RESULTS) --name mcu-check-catches-double || rc=1; \
	tests/mcu/check-image $(MCU_ELF) --budget $(MCU_OUT)/run.json \
		--stack-budget $(MCU_STACK_BUDGET_BYTES) --insn-budget $(MCU_INSN_BUDGET) \
		--text-budget $(MCU_TEXT_BUDGET_BYTES) --results $(MCU_RESULTS) || rc=1; \
	exit $$rc

mcu-bench: $(MCU_ELF) $(OUT)/mcu-mdi/og-firmware.elf
	$(Q)MCU_QEMU=$(MCU_QEMU) tests/mcu/run-image $(MCU_ELF) $(MCU_TIMEOUT_S) $(MCU_OUT)/run.json \
		> /dev/null; \
	tests/mcu/check-image $(MCU_ELF) --bench $(MCU_OUT)/run.json \
		--mdi-image $(OUT)/mcu-mdi/og-firmware.elf | tee $(MCU_OUT)/bench.json
