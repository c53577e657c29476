# mk/mcu.mk - the MCU images (hal/mcu) under QEMU's mps2 boards; included by the Makefile (it
# uses OUT, Q, CFLAGS_WARN, FIRMWARE_SRC and STAMP from there). docs/mcu.md.
#
# The image family: one image per CPU/arch + defines + QEMU machine (mcu_family below), each
# with its build, run, check, budgets and figures:
#   M4F       Cortex-M4F (FPv4-SP, hard float), float build, QEMU mps2-an386: $(OUT)/mcu
#   M3_FLOAT  Cortex-M3 (no FPU, soft float), float build (og_real = float in libgcc's
#             single-precision routines), QEMU mps2-an385: $(OUT)/mcu-m3-float
#   M3_FIXED  Cortex-M3, the fixed build ($(MCU_M3_FIXED_DEFINES): the servo path in Q formats),
#             QEMU mps2-an385: $(OUT)/mcu-m3-fixed; mcu-test and mcu-bench take it unless
#             MCU_FIXED=0
#
#   make mcu        $(OUT)/mcu/og-firmware.elf (and .map): firmware/*.c in the float build, the
#                   port (hal/mcu) and the test bench (tests/mcu: three simulated drives, the
#                   thesis path); make mcu-m3-float: the same for the Cortex-M3
#   make mcu-run    run it under qemu-system-arm -icount shift=0 and print its JSON line; fails
#                   on a fault, on not reaching the end of the path, or after MCU_TIMEOUT_S
#                   (mcu-run-m3-float: the Cortex-M3 image on mps2-an385)
#   make mcu-check  the linked image: no soft-double helper reachable from the servo context
#                   (og_app_cycle, og_app_tick, og_app_rx), no heap; text/data/bss; the soft-float
#                   helpers reachable are counted (mcu-check-m3-float: many; mcu-check-m3-fixed:
#                   those of its event paths, faults, messages, the first pose: docs/mcu.md)
#   make mcu-test   for each image of MCU_TEST_IMAGES: the run, the check, that the check catches
#                   the image's canary (when it has one), and the budgets, as "mcu NAME passed
#                   failed" lines in $(OUT)/test-results.txt (fails when a run, a check or a
#                   canary fails; an exceeded budget is recorded); the same check of the fixed
#                   servo path's bench (tests/mcu/fx_bench.c, timed after the run: "mcu
#                   mcu-check-fx-path<TAG>", its canary) and, on the Cortex-M3 images, its largest
#                   period against MCU_FX_PATH_INSN_BUDGET ("mcu mcu-budget-fx-path<TAG>")
#   make mcu-bench  one JSON object of the figures ($(OUT)/mcu/bench.json): the M4F's, and one
#                   object per other image ("m3_float": the same figures); "fx_servo_path" in each
#                   (the fixed servo path alone: mean, max, split; docs/mcu.md)
#
# Other images of each family: $(DIR)-split (link-time wrappers split the cycle's instructions by
# part; each costs ~20 instructions inside its figures) and $(DIR)-canary (a double, or a float
# for the fixed image, added inside the cycle by tests/mcu/profile.c: the check must catch it);
# the M4F also has mcu-mdi (the MDI front end linked in: the size of the G-code interpreter and
# planner).
#
# MCU_OPT: -O2 plus complete peeling of small loops (the 3x3 kinematics and dynamics): 28 % fewer
# instructions per cycle than -O2 alone (7128 against 9931 on the path, M4F) for 8 kB more text.
# MCU_OPT=-Os is the smallest (41 kB without the bench) and the slowest (10 284).

MCU_CC ?= arm-none-eabi-gcc
MCU_SIZE ?= arm-none-eabi-size
MCU_QEMU ?= qemu-system-arm
MCU_OPT ?= -O2 -fpeel-loops
MCU_TIMEOUT_S ?= 120
MCU_FIXED ?= 1

# Budgets (check-image --budget): an exceeded one is a failed count on its "mcu mcu-budget<TAG>"
# line (make test's summary counts it), not a failure of mcu-test. Each image takes these unless
# MCU_<KEY>_STACK_BUDGET_BYTES, MCU_<KEY>_INSN_BUDGET or MCU_<KEY>_TEXT_BUDGET_BYTES is set. The
# M3-float image's instruction budget is not the servo's 10 000 (soft float costs 8.6 times the
# M4F's instructions on the path, docs/mcu.md): it is a regression guard, 24 % over its largest
# period when it was set (92 520, approach); its text budget has room for libgcc's and libm's
# soft-float routines (73 088 then). The M3-fixed image's: the issue's 12 000 instructions per
# period on the path, every period's (MCU_M3_FIXED_INSN_PATH_BUDGET: 11 680 at most when set, at
# the circle's start, where the smoothed Coulomb term's tanh runs on every axis) and so the mean
# (MCU_M3_FIXED_INSN_MEAN_BUDGET: 10 203 then); every phase's largest period guarded 22 % over
# it when set (21 280, taking the first pose while enabling); its text holds both the og_real
# controller and the fixed path (110 565 bytes then).
MCU_STACK_BUDGET_BYTES ?= 2048
MCU_INSN_BUDGET ?= 10000
MCU_TEXT_BUDGET_BYTES ?= 65536
MCU_M3_FLOAT_INSN_BUDGET ?= 115000
MCU_M3_FLOAT_TEXT_BUDGET_BYTES ?= 81920
MCU_M3_FIXED_INSN_MEAN_BUDGET ?= 12000
MCU_M3_FIXED_INSN_PATH_BUDGET ?= 12000
MCU_M3_FIXED_INSN_BUDGET ?= 26000
MCU_M3_FIXED_TEXT_BUDGET_BYTES ?= 131072
# The fixed-point servo path on its own (tests/mcu/fx_bench.c: two trajectory samples, the
# feedback's conversions, og_fx_ctl_step), its largest period on the thesis path: the issue's
# target for the Cortex-M3 (controller + motion + servo within 12 000 instructions), recorded on
# the "mcu mcu-budget-fx-path<TAG>" line of each Cortex-M3 image (MCU_<KEY>_FX_PATH_INSN_BUDGET;
# the M4F has none unless MCU_M4F_FX_PATH_INSN_BUDGET is set), as the budgets above.
MCU_FX_PATH_INSN_BUDGET ?= 12000

ifeq ($(FIRMWARE_SRC),)
$(error mk/mcu.mk: include it after FIRMWARE_SRC and CFLAGS_WARN are set)
endif

# CPU/arch and defines of the images.
MCU_ARCH_M4F := -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard
MCU_ARCH_M3 := -mcpu=cortex-m3 -mthumb -mfloat-abi=soft
MCU_M4F_DEFINES := -DOG_REAL_FLOAT
MCU_M3_FLOAT_DEFINES := -DOG_REAL_FLOAT
MCU_M3_FIXED_DEFINES := -DOG_REAL_FLOAT -DOG_REAL_FIXED

MCU_CFLAGS := $(CFLAGS_WARN) -Wdouble-promotion -fno-math-errno $(MCU_OPT) -g \
	-ffunction-sections -fdata-sections -MD -MP -I.
MCU_COMMA := ,
# The bench runs og_app_rx, og_app_tick and og_app_cycle in the servo interrupt (tests/mcu/main.c);
# then the fixed-point servo path on its own (tests/mcu/fx_bench.c), whose timed function and
# finer split are checked apart (MCU_FX_CHECK: no soft-float or soft-double helper, no libm).
MCU_LDFLAGS := -nostartfiles --specs=nano.specs -T hal/mcu/mcu.ld -Wl,--gc-sections \
	$(patsubst %,-Wl$(MCU_COMMA)--wrap=%,og_app_rx og_app_tick og_app_cycle)
MCU_LIBS := -lm -lc -lgcc
MCU_SRC := $(FIRMWARE_SRC) hal/port.c $(wildcard hal/mcu/*.c) tests/mcu/main.c tests/mcu/sim402.c \
	tests/mcu/fx_bench.c
MCU_FX_CHECK := --no-soft-float --entry og_mcu_fx_bench_period --entry og_mcu_fx_bench_parts \
	--context "the fixed servo path's bench"
MCU_WRAP := $(patsubst %,-Wl$(MCU_COMMA)--wrap=%,og_mot_step_ff og_mot_step_ff_fx og_servo_cycle \
	og_servo_cycle_fx og_cia402_step og_co_send_rpdos og_kin_mgd)
MCU_RESULTS := $(OUT)/test-results.txt
MCU_SETUP := $(if $(STAMP),| $(STAMP))

.PHONY: mcu mcu-run mcu-check mcu-test mcu-bench mcu-force

# $(call mcu_image,DIR,ARCH,DEFINES,EXTRA_SRC,EXTRA_LDFLAGS): the rules of one image in DIR.
define mcu_image
$(1)/.flags: mcu-force
	@mkdir -p $$(@D)
	@echo '$$(MCU_CFLAGS) $(2) $(3) $(5)' | cmp -s - $$@ || echo '$$(MCU_CFLAGS) $(2) $(3) $(5)' > $$@

$(1)/%.o: %.c $(1)/.flags $(MCU_SETUP)
	@mkdir -p $$(@D)
	@$$(if $$(Q),echo "  MCU CC  $$@")
	$$(Q)$$(MCU_CC) $(2) $$(MCU_CFLAGS) $(3) -c $$< -o $$@

$(1)/og-firmware.elf: $$(patsubst %.c,$(1)/%.o,$$(MCU_SRC) $(4)) hal/mcu/mcu.ld $(1)/.flags
	@$$(if $$(Q),echo "  MCU LD  $$@")
	$$(Q)$$(MCU_CC) $(2) $$(MCU_LDFLAGS) $(5) -Wl,-Map=$(1)/og-firmware.map \
		$$(patsubst %.c,$(1)/%.o,$$(MCU_SRC) $(4)) $$(MCU_LIBS) -o $$@
endef

# $(call mcu_family,KEY,TAG,ARCH,DEFINES,QEMU_MACHINE QEMU_CPU,CHECK_OPTIONS,CANARY)
#   KEY      variables MCU_<KEY>_*; the image's object in bench.json is KEY in lower case
#   TAG      suffix of its directory $(OUT)/mcu<TAG>, its targets (mcu<TAG>, mcu-run<TAG>,
#            mcu-check<TAG>) and its result lines (mcu-run<TAG> ...); the M4F's is empty
#   CHECK_OPTIONS  tests/mcu/check-image's (--no-soft-float: soft-float helpers refused too)
#   CANARY   "DEFINE FUNCTION": the canary image built with -DDEFINE, whose helper the check must
#            find through FUNCTION; empty: no canary
# Without the -split image's run the bench has no split of the cycle; every image has one.
define mcu_family
MCU_$(1)_TAG := $(2)
MCU_$(1)_DIR := $(OUT)/mcu$(2)
MCU_$(1)_ELF := $(OUT)/mcu$(2)/og-firmware.elf
MCU_$(1)_SPLIT_ELF := $(OUT)/mcu$(2)-split/og-firmware.elf
MCU_$(1)_CANARY_ELF := $(if $(7),$(OUT)/mcu$(2)-canary/og-firmware.elf)
MCU_$(1)_CANARY_VIA := $(word 2,$(7))
MCU_$(1)_CANARY_NAME := mcu-check-catches-$(if $(findstring DOUBLE,$(word 1,$(7))),double,float)$(2)
MCU_$(1)_QEMU_ARGS := --machine $(word 1,$(5)) --cpu $(word 2,$(5))
MCU_$(1)_CHECK := $(6)
MCU_$(1)_JSON_KEY := $(call mcu_lc,$(1))
MCU_$(1)_STACK_BUDGET_BYTES ?= $$(MCU_STACK_BUDGET_BYTES)
MCU_$(1)_INSN_BUDGET ?= $$(MCU_INSN_BUDGET)
MCU_$(1)_TEXT_BUDGET_BYTES ?= $$(MCU_TEXT_BUDGET_BYTES)
MCU_$(1)_FX_PATH_INSN_BUDGET ?= $(if $(filter cortex-m3,$(word 2,$(5))),$$(MCU_FX_PATH_INSN_BUDGET))
MCU_FAMILIES += $(1)

$$(eval $$(call mcu_image,$(OUT)/mcu$(2),$(3),$(4),,))
$$(eval $$(call mcu_image,$(OUT)/mcu$(2)-split,$(3),$(4) -DOG_MCU_SPLIT,tests/mcu/profile.c,$$(MCU_WRAP)))
$(if $(7),$$(eval $$(call mcu_image,$(OUT)/mcu$(2)-canary,$(3),$(4) -DOG_MCU_SPLIT -D$(word 1,$(7)),tests/mcu/profile.c,$$(MCU_WRAP))))

.PHONY: mcu$(2) mcu-run$(2) mcu-check$(2)
mcu$(2): $(OUT)/mcu$(2)/og-firmware.elf
	$$(Q)$$(MCU_SIZE) $$<

mcu-run$(2): $(OUT)/mcu$(2)/og-firmware.elf
	$$(Q)MCU_QEMU=$$(MCU_QEMU) tests/mcu/run-image $$< $$(MCU_TIMEOUT_S) $(OUT)/mcu$(2)/run.json \
		$$(MCU_$(1)_QEMU_ARGS)

mcu-check$(2): $(OUT)/mcu$(2)/og-firmware.elf
	$$(Q)tests/mcu/check-image $$< $$(MCU_$(1)_CHECK)
endef

# Lower case (the key of an image's object in bench.json).
mcu_lc = $(shell printf '%s' '$(1)' | tr A-Z a-z)

# The images: one line each. The first is the reference of mcu-bench's JSON (the others are
# objects in it). Without MDI the HAL table has no mdi_request (tests/mcu/main.c): the G-code
# interpreter and planner are not linked in; the M4F's mcu-mdi image links them to measure them.
$(eval $(call mcu_family,M4F,,$(MCU_ARCH_M4F),$(MCU_M4F_DEFINES),mps2-an386 cortex-m4,,OG_MCU_CANARY_DOUBLE __wrap_og_servo_cycle))
$(eval $(call mcu_family,M3_FLOAT,-m3-float,$(MCU_ARCH_M3),$(MCU_M3_FLOAT_DEFINES),mps2-an385 cortex-m3,,))
$(eval $(call mcu_family,M3_FIXED,-m3-fixed,$(MCU_ARCH_M3),$(MCU_M3_FIXED_DEFINES),mps2-an385 cortex-m3,,OG_MCU_CANARY_FLOAT __wrap_og_servo_cycle_fx))
$(eval $(call mcu_image,$(OUT)/mcu-mdi,$(MCU_ARCH_M4F),$(MCU_M4F_DEFINES) -DOG_MCU_MDI,,))

# What mcu-test and mcu-bench take.
MCU_TEST_IMAGES := M4F M3_FLOAT $(if $(filter 1,$(MCU_FIXED)),M3_FIXED)

# The names the Makefile and older command lines use: the M4F image.
MCU_OUT := $(MCU_M4F_DIR)
MCU_ELF := $(MCU_M4F_ELF)
MCU_SPLIT_ELF := $(MCU_M4F_SPLIT_ELF)
MCU_CANARY_ELF := $(MCU_M4F_CANARY_ELF)
MCU_MDI_ELF := $(OUT)/mcu-mdi/og-firmware.elf

# $(call mcu_test_steps,KEY): one image's run, check, canary and budgets (shell, in mcu-test);
# the fixed servo path's bench checked too ("mcu mcu-check-fx-path<TAG>"; with the canary image,
# whose timed function holds the canary's double or float too, "mcu-check-fx-path-catches-...")
# and, on a Cortex-M3 image, its largest period against MCU_<KEY>_FX_PATH_INSN_BUDGET.
define mcu_test_steps
MCU_QEMU=$(MCU_QEMU) tests/mcu/run-image $(MCU_$(1)_ELF) $(MCU_TIMEOUT_S) \
		$(MCU_$(1)_DIR)/run.json $(MCU_$(1)_QEMU_ARGS) --name mcu-run$(MCU_$(1)_TAG) \
		--results $(MCU_RESULTS) || rc=1; \
	tests/mcu/check-image $(MCU_$(1)_ELF) $(MCU_$(1)_CHECK) --name mcu-check$(MCU_$(1)_TAG) \
		--results $(MCU_RESULTS) || rc=1; \
	$(if $(MCU_$(1)_CANARY_ELF),tests/mcu/check-image $(MCU_$(1)_CANARY_ELF) $(MCU_$(1)_CHECK) \
		--expect-via $(MCU_$(1)_CANARY_VIA) --name $(MCU_$(1)_CANARY_NAME) \
		--results $(MCU_RESULTS) || rc=1;) \
	tests/mcu/check-image $(MCU_$(1)_ELF) $(MCU_FX_CHECK) --name mcu-check-fx-path$(MCU_$(1)_TAG) \
		--results $(MCU_RESULTS) || rc=1; \
	$(if $(MCU_$(1)_CANARY_ELF),tests/mcu/check-image $(MCU_$(1)_CANARY_ELF) $(MCU_FX_CHECK) \
		--expect-via og_mcu_fx_bench_period \
		--name $(subst mcu-check-,mcu-check-fx-path-,$(MCU_$(1)_CANARY_NAME)) \
		--results $(MCU_RESULTS) || rc=1;) \
	if [ -s $(MCU_$(1)_DIR)/run.json ]; then \
		tests/mcu/check-image $(MCU_$(1)_ELF) --budget $(MCU_$(1)_DIR)/run.json \
		--stack-budget $(MCU_$(1)_STACK_BUDGET_BYTES) --insn-budget $(MCU_$(1)_INSN_BUDGET) \
		--text-budget $(MCU_$(1)_TEXT_BUDGET_BYTES) --name mcu-budget$(MCU_$(1)_TAG) \
		$(if $(MCU_$(1)_INSN_MEAN_BUDGET),--insn-mean-budget $(MCU_$(1)_INSN_MEAN_BUDGET)) \
		$(if $(MCU_$(1)_INSN_PATH_BUDGET),--insn-path-budget $(MCU_$(1)_INSN_PATH_BUDGET)) \
		--results $(MCU_RESULTS); \
		$(if $(MCU_$(1)_FX_PATH_INSN_BUDGET),tests/mcu/check-image $(MCU_$(1)_ELF) \
		--fx-path-budget $(MCU_$(1)_DIR)/run.json --insn-budget $(MCU_$(1)_FX_PATH_INSN_BUDGET) \
		--name mcu-budget-fx-path$(MCU_$(1)_TAG) --results $(MCU_RESULTS);) fi;
endef

# $(call mcu_bench_runs,KEY): its image and its split image run for the figures; their own run
# files (mcu-bench and mcu-test may run at once, make -j).
define mcu_bench_runs
MCU_QEMU=$(MCU_QEMU) tests/mcu/run-image $(MCU_$(1)_ELF) $(MCU_TIMEOUT_S) \
		$(MCU_$(1)_DIR)/bench-run.json $(MCU_$(1)_QEMU_ARGS) > /dev/null; \
	MCU_QEMU=$(MCU_QEMU) tests/mcu/run-image $(MCU_$(1)_SPLIT_ELF) $(MCU_TIMEOUT_S) \
		$(MCU_$(1)_DIR)-split/bench-run.json $(MCU_$(1)_QEMU_ARGS) > /dev/null;
endef

MCU_BENCH_FIRST := $(firstword $(MCU_TEST_IMAGES))
MCU_BENCH_OTHERS := $(wordlist 2,$(words $(MCU_TEST_IMAGES)),$(MCU_TEST_IMAGES))

# Every step runs and records its line; the target fails after them when a run, a check or a
# canary failed.
mcu-test: $(foreach k,$(MCU_TEST_IMAGES),$(MCU_$(k)_ELF) $(MCU_$(k)_CANARY_ELF))
	$(Q)rc=0; \
	$(foreach k,$(MCU_TEST_IMAGES),$(call mcu_test_steps,$(k))) \
	exit $$rc

mcu-bench: $(foreach k,$(MCU_TEST_IMAGES),$(MCU_$(k)_ELF) $(MCU_$(k)_SPLIT_ELF)) $(MCU_MDI_ELF)
	$(Q)$(foreach k,$(MCU_TEST_IMAGES),$(call mcu_bench_runs,$(k))) \
	tests/mcu/check-image $(MCU_$(MCU_BENCH_FIRST)_ELF) --bench $(MCU_$(MCU_BENCH_FIRST)_DIR)/bench-run.json \
		--split-run $(MCU_$(MCU_BENCH_FIRST)_DIR)-split/bench-run.json --mdi-image $(MCU_MDI_ELF) \
		$(foreach k,$(MCU_BENCH_OTHERS),--image $(MCU_$(k)_JSON_KEY) $(MCU_$(k)_ELF) \
		$(MCU_$(k)_DIR)/bench-run.json $(MCU_$(k)_DIR)-split/bench-run.json) \
		| tee $(MCU_M4F_DIR)/bench.json
