# Orthoglide controller: build, test, demo and benchmarks.
#
#   make            build the tools into $(OUT)/bin (og-kin, og-bench)
#   make test       unit tests, double, float and fixed builds, each under ASan + UBSan
#   make demo       the thesis program, hardware-in-the-loop on vcan0 (og-firmware + og-plant)
#   make bench      og-bench and the MCU figures (Cortex-M4F, Cortex-M3), JSON
#   make mcu        the Cortex-M4F image (hal/mcu; also mcu-m3: Cortex-M3); mcu-run, mcu-check, mcu-test: docs/mcu.md
#   make REAL=float build with og_real = float
#   make REAL=fixed the servo path in Q-format integers (og_real = double elsewhere:
#                   docs/fixed-point.md)
#   make V=1        show the commands
#
# Dependencies (Debian packages) are installed once by tools/setup-deps.

OUT ?= build
REAL ?= double
SAN ?=

ifeq ($(V),1)
Q :=
else
Q := @
endif

ifeq ($(filter $(REAL),double float fixed),)
$(error REAL must be double, float or fixed, not '$(REAL)')
endif

# Build directory of this variant; the plain double build's programs go to $(OUT)/bin.
B := $(OUT)/$(REAL)$(if $(filter ub,$(SAN)),-ubsan,$(if $(SAN),-san))
ifeq ($(REAL)$(SAN),double)
BIN := $(OUT)/bin
else
BIN := $(B)/bin
endif

CFLAGS_WARN := -std=c11 -Wall -Wextra -Werror -Wshadow -Wstrict-prototypes -Wmissing-prototypes \
	-Wvla -Wpointer-arith
CFLAGS_OPT ?= -O2 -g
CPPFLAGS_REAL := $(if $(filter float,$(REAL)),-DOG_REAL_FLOAT)$(if $(filter fixed,$(REAL)),-DOG_REAL_FIXED)
SANITIZE := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
# AddressSanitizer cannot run inside User-Mode Linux (no room for its shadow memory): the HIL
# runs use SAN=ub, UndefinedBehaviorSanitizer alone.
SANITIZE_UB := -fsanitize=undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
SANFLAGS := $(if $(filter ub,$(SAN)),$(SANITIZE_UB),$(if $(SAN),$(SANITIZE)))
CFLAGS := $(CFLAGS_WARN) $(CFLAGS_OPT) $(SANFLAGS) -MD -MP $(CPPFLAGS_REAL) -I.
# The core must never promote to double silently in the float build.
CFLAGS_FIRMWARE := $(if $(filter float,$(REAL)),-Wdouble-promotion)
CFLAGS_HAL := -D_POSIX_C_SOURCE=200809L
CXXFLAGS := -std=c++17 -Wall -Wextra -Werror -Wshadow $(CFLAGS_OPT) $(SANFLAGS) -MD -MP \
	$(CPPFLAGS_REAL) -I. $(shell pkg-config --cflags eigen3 2>/dev/null || echo -I/usr/include/eigen3)
LDFLAGS := $(SANFLAGS)
INIH_LIBS = $(shell pkg-config --libs inih 2>/dev/null || echo -linih)

STAMP := $(OUT)/.setup-done
VENV := $(OUT)/venv

FIRMWARE_SRC := $(wildcard firmware/*.c)
HAL_SRC := $(filter-out hal/linux/cmd_%.c,$(wildcard hal/linux/*.c)) hal/port.c
PROGRAMS := og-kin og-bench og-sim og-firmware og-plant
PLANT_SRC := $(filter-out sim_plant/cmd_%.cpp,$(wildcard sim_plant/*.cpp))
TEST_SRC := $(wildcard tests/firmware/test_*.c) $(wildcard tests/hal/test_*.c)
TEST_CXX_SRC := $(wildcard tests/sim_plant/test_*.cpp)
TEST_COMMON := tests/og_test.c

FIRMWARE_OBJ := $(FIRMWARE_SRC:%.c=$(B)/%.o)
HAL_OBJ := $(HAL_SRC:%.c=$(B)/%.o)
PLANT_OBJ := $(PLANT_SRC:%.cpp=$(B)/%.o)
TEST_BIN := $(TEST_SRC:%.c=$(B)/%) $(TEST_CXX_SRC:%.cpp=$(B)/%)
LIBCORE := $(B)/libogcore.a
LIBHAL := $(B)/libog_linux.a
LIBPLANT := $(B)/libogplant.a

.PHONY: all setup test check hil hil-system demo bench clean format fresh-check
.SECONDARY:

all: $(PROGRAMS:%=$(BIN)/%)

setup: $(STAMP)

$(STAMP): tools/setup-deps tools/deps-apt.txt tools/pyproject.toml
	@mkdir -p $(@D)
	$(Q)./tools/setup-deps $(OUT)
	@touch $@

$(B)/firmware/%.o: firmware/%.c | $(STAMP)
	@mkdir -p $(@D)
	@$(if $(Q),echo "  CC      $@")
	$(Q)$(CC) $(CFLAGS) $(CFLAGS_FIRMWARE) -c $< -o $@

$(B)/hal/%.o: hal/%.c | $(STAMP)
	@mkdir -p $(@D)
	@$(if $(Q),echo "  CC      $@")
	$(Q)$(CC) $(CFLAGS) $(CFLAGS_HAL) -c $< -o $@

$(B)/tests/%.o: tests/%.c | $(STAMP)
	@mkdir -p $(@D)
	@$(if $(Q),echo "  CC      $@")
	$(Q)$(CC) $(CFLAGS) $(CFLAGS_HAL) -Itests -c $< -o $@

$(B)/cmd/%.o: cmd/%.c | $(STAMP)
	@mkdir -p $(@D)
	@$(if $(Q),echo "  CC      $@")
	$(Q)$(CC) $(CFLAGS) $(CFLAGS_HAL) -c $< -o $@

$(B)/sim_plant/%.o: sim_plant/%.cpp | $(STAMP)
	@mkdir -p $(@D)
	@$(if $(Q),echo "  CXX     $@")
	$(Q)$(CXX) $(CXXFLAGS) -c $< -o $@

$(B)/tests/%.o: tests/%.cpp | $(STAMP)
	@mkdir -p $(@D)
	@$(if $(Q),echo "  CXX     $@")
	$(Q)$(CXX) $(CXXFLAGS) -Itests -c $< -o $@

$(LIBPLANT): $(PLANT_OBJ)
	$(Q)rm -f $@ && ar rcs $@ $^

$(LIBCORE): $(FIRMWARE_OBJ)
	$(Q)rm -f $@ && ar rcs $@ $^

$(LIBHAL): $(HAL_OBJ)
	$(Q)rm -f $@ && ar rcs $@ $^

# og-firmware is the Linux port's program; og-kin and og-bench are host tools over the core (cmd/).
$(BIN)/og-firmware: $(B)/hal/linux/cmd_firmware.o $(LIBHAL) $(LIBCORE)
	@mkdir -p $(@D)
	@$(if $(Q),echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) $^ $(INIH_LIBS) -lm -o $@

$(BIN)/og-kin: $(B)/cmd/og_kin.o $(LIBHAL) $(LIBCORE)
	@mkdir -p $(@D)
	@$(if $(Q),echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) $^ $(INIH_LIBS) -lm -o $@

$(BIN)/og-bench: $(B)/cmd/og_bench.o $(B)/cmd/topp_bound.o $(LIBPLANT) $(LIBHAL) $(LIBCORE)
	@mkdir -p $(@D)
	@$(if $(Q),echo "  LD      $@")
	$(Q)$(CXX) $(LDFLAGS) $^ $(INIH_LIBS) -lm -o $@

$(BIN)/og-sim $(BIN)/og-plant: $(BIN)/og-%: $(B)/sim_plant/cmd_%.o $(LIBPLANT) $(LIBHAL) $(LIBCORE)
	@mkdir -p $(@D)
	@$(if $(Q),echo "  LD      $@")
	$(Q)$(CXX) $(LDFLAGS) $^ $(INIH_LIBS) -lm -o $@

$(B)/tests/firmware/%: $(B)/tests/firmware/%.o $(B)/tests/og_test.o $(LIBCORE)
	@mkdir -p $(@D)
	@$(if $(Q),echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) $^ -lcmocka -lm -o $@

# The controller's tests run it through the port loop over three fake drives.
$(B)/tests/firmware/test_app: $(B)/tests/firmware/fake_drives.o $(B)/hal/port.o

$(B)/tests/hal/%: $(B)/tests/hal/%.o $(B)/tests/og_test.o $(LIBHAL) $(LIBCORE)
	@mkdir -p $(@D)
	@$(if $(Q),echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) $^ -lcmocka $(INIH_LIBS) -lm -o $@

$(B)/tests/sim_plant/%: $(B)/tests/sim_plant/%.o $(B)/tests/og_test.o $(LIBPLANT) $(LIBHAL) $(LIBCORE)
	@mkdir -p $(@D)
	@$(if $(Q),echo "  LD      $@")
	$(Q)$(CXX) $(LDFLAGS) $^ -lcmocka $(INIH_LIBS) -lm -o $@

# Build and run this variant's tests; results are appended to $(OUT)/test-results.txt.
check: $(TEST_BIN) $(PROGRAMS:%=$(BIN)/%)
	$(Q)OG_BIN=$(BIN) tests/run-tests $(OUT)/test-results.txt "$(REAL)$(if $(SAN),-san)" $(TEST_BIN)

# Hardware-in-the-loop: the tests that need vcan0, through tools/vcan-run (natively, or inside
# User-Mode Linux where the kernel has no SocketCAN: docs/hil.md).
HIL_TESTS := $(B)/tests/hal/test_can_socket $(B)/tests/hal/test_periodic
hil: $(HIL_TESTS) $(PROGRAMS:%=$(BIN)/%)
	$(Q)OG_BIN=$(BIN) tools/vcan-run tests/run-tests $(OUT)/test-results.txt \
		"$(REAL)-$(SAN)-hil" $(HIL_TESTS)

# The system HIL tests (tests/hil: og-firmware + og-plant on vcan0, python canopen, candump), in
# make test too: in lockstep (--clock bus) at the machine's 1 ms, equal to og-sim period by
# period on any host; the few tests of real-time behaviour at 4 ms assert only what holds on a
# loaded host (docs/hil.md). No test is ever rerun.
HIL_PYTEST = $(VENV)/bin/python -m pytest -q -p no:cacheprovider -s tests/hil
# The fixed-point build's og-firmware on vcan0 (docs/fixed-point.md): the lockstep tests, each
# og-firmware against the fixed build's og-sim command for command.
HIL_FIXED_PYTEST = $(VENV)/bin/python -m pytest -q -p no:cacheprovider -s tests/hil/test_hil.py \
	tests/hil/test_program_mdi.py -k lockstep
hil-system: $(PROGRAMS:%=$(BIN)/%) | $(STAMP)
	$(Q)OG_BIN=$(BIN) tools/vcan-run $(HIL_PYTEST)

test: $(STAMP)
	@rm -f $(OUT)/test-results.txt
	$(Q)$(MAKE) --no-print-directory REAL=double SAN=1 check
	$(Q)$(MAKE) --no-print-directory REAL=float SAN=1 check
	$(Q)$(MAKE) --no-print-directory REAL=fixed SAN=1 check
	$(Q)$(MAKE) --no-print-directory REAL=double SAN=ub hil
	$(Q)$(MAKE) --no-print-directory REAL=double fuzz-run
	$(Q)$(MAKE) --no-print-directory mcu-test
	$(Q)$(VENV)/bin/ruff check --config tools/pyproject.toml tools tests/tools tests/hil
	$(Q)$(MAKE) --no-print-directory $(PROGRAMS:%=$(BIN)/%)
	$(Q)OG_BIN=$(BIN) OG_BIN_FIXED=$(OUT)/fixed-san/bin tests/run-tests --pytest \
		$(OUT)/test-results.txt python \
		$(VENV)/bin/python -m pytest -q -p no:cacheprovider tests/tools
	$(Q)OG_BIN=$(BIN) OG_VCAN_MERGE=1 tests/run-tests --pytest $(OUT)/test-results.txt \
		hil-system tools/vcan-run $(HIL_PYTEST)
	$(Q)$(MAKE) --no-print-directory REAL=fixed SAN=ub $(PROGRAMS:%=$(OUT)/fixed-ubsan/bin/%)
	$(Q)OG_BIN=$(OUT)/fixed-ubsan/bin OG_VCAN_MERGE=1 tests/run-tests --pytest \
		$(OUT)/test-results.txt hil-fixed tools/vcan-run $(HIL_FIXED_PYTEST)
	$(Q)tests/run-tests --summary $(OUT)/test-results.txt

# The demo: the thesis program checked, then run hardware-in-the-loop (og-firmware + og-plant on
# vcan0, natively or in User-Mode Linux: tools/hil-demo): at the machine's 1 ms in lockstep,
# against og-sim with the same config, then in real time with its timing figures (docs/hil.md).
DEMO_PROGRAM := examples/thesis_circle.ngc
demo: $(PROGRAMS:%=$(BIN)/%) | $(STAMP)
	@mkdir -p $(OUT)/demo
	$(Q)$(BIN)/og-kin --config config/orthoglide.ini peaks thesis-circle
	$(Q)$(BIN)/og-kin --config config/orthoglide.ini path thesis-circle > $(OUT)/demo/thesis_path.csv
	$(Q)$(BIN)/og-firmware --check $(DEMO_PROGRAM) --config config/orthoglide.ini
	$(Q)OG_VCAN_MERGE=1 tools/vcan-run tools/hil-demo $(BIN) $(OUT)/demo $(DEMO_PROGRAM)
	$(Q)$(BIN)/og-sim --config config/orthoglide.ini --plant config/plant.ini \
		--program $(DEMO_PROGRAM) --duration 12 --log $(OUT)/demo/sim.csv \
		--summary-json $(OUT)/demo/sim.json > /dev/null 2>&1
	@echo "== lockstep, 1 ms (config/orthoglide.ini), against og-sim:"
	$(Q)$(VENV)/bin/ogtool report $(OUT)/demo/hil.json --sim $(OUT)/demo/sim.json \
		--bus-log $(OUT)/demo/hil-bus.log --compare-logs $(OUT)/demo/hil.csv $(OUT)/demo/sim.csv
	@echo "== real time ($$(cat $(OUT)/demo/rt-config.txt)):"
	$(Q)$(VENV)/bin/ogtool report $(OUT)/demo/rt.json --bus-log $(OUT)/demo/rt-bus.log
	$(Q)$(VENV)/bin/ogtool plot $(OUT)/demo/hil.csv -o $(OUT)/demo/plots > /dev/null
	@echo "HIL runs: $(OUT)/demo/hil.csv, hil.json (lockstep), rt.json (real time)," \
		"bus logs $(OUT)/demo/hil-bus.log, rt-bus.log (candump -L; canplayer, python -m can.player);" \
		"og-sim: $(OUT)/demo/sim.json; plots: $(OUT)/demo/plots/*.png"

# The newcomer's test: make demo and make test on a minimal Debian root made now (debootstrap),
# with nothing of this machine's but its package sources (tools/fresh-check, docs/fresh-machine.md).
# Root only; FRESH_KEEP=1 reuses the root between runs.
fresh-check:
	$(Q)tools/fresh-check $(OUT)

# The host figures (og-bench) and the MCU figures (mcu-bench: M4F, m3_float) in one JSON object.
bench: $(BIN)/og-bench
	$(Q)$(BIN)/og-bench --config config/orthoglide.ini > $(OUT)/bench-host.json
	$(Q)$(MAKE) --no-print-directory mcu-bench > /dev/null
	$(Q)$(VENV)/bin/python -c 'import json, sys; h = json.load(open(sys.argv[1])); \
		h["mcu"] = json.load(open(sys.argv[2])); print(json.dumps(h, indent=1))' \
		$(OUT)/bench-host.json $(OUT)/mcu/bench.json | tee $(OUT)/bench.json

# ----- fuzzing (clang + libFuzzer) -----
#   make fuzz        build $(B)/fuzz/fuzz_gcode (G-code interpreter, planner and pre-check)
#   make fuzz-run    run it FUZZ_TIME seconds from examples/ and record the result (make test: 20 s)
FUZZ_CC ?= clang
FUZZ_TIME ?= 20
FUZZ_BIN := $(B)/fuzz/fuzz_gcode
FUZZ_CFLAGS := $(CFLAGS_WARN) -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
	-fno-omit-frame-pointer $(CPPFLAGS_REAL) $(CFLAGS_FIRMWARE) -I.

.PHONY: fuzz fuzz-run

fuzz: $(FUZZ_BIN)

$(FUZZ_BIN): tests/fuzz/fuzz_gcode.c $(FIRMWARE_SRC) $(wildcard firmware/*.h) | $(STAMP)
	@mkdir -p $(@D)
	@$(if $(Q),echo "  FUZZ    $@")
	$(Q)$(FUZZ_CC) $(FUZZ_CFLAGS) tests/fuzz/fuzz_gcode.c $(FIRMWARE_SRC) -lm -o $@

# New inputs go to $(OUT)/fuzz-corpus, crashes to $(OUT)/fuzz-artifacts; the log to $(OUT)/fuzz.log.
fuzz-run: $(FUZZ_BIN)
	@mkdir -p $(OUT)/fuzz-corpus $(OUT)/fuzz-artifacts
	$(Q)if $(FUZZ_BIN) -max_total_time=$(FUZZ_TIME) -max_len=2048 -dict=tests/fuzz/gcode.dict \
		-artifact_prefix=$(OUT)/fuzz-artifacts/ -print_final_stats=1 \
		$(OUT)/fuzz-corpus examples > $(OUT)/fuzz.log 2>&1; then r="1 0"; \
	else r="0 1"; tail -n 40 $(OUT)/fuzz.log; fi; \
	echo "$(REAL)-fuzz fuzz_gcode $$r" >> $(OUT)/test-results.txt; \
	grep -E '^Done|number_of_executed_units|peak_rss' $(OUT)/fuzz.log | sed 's/^/[fuzz] /'

# ----- the MCU ports under QEMU (Cortex-M4F, Cortex-M3) (hal/mcu, tests/mcu, docs/mcu.md) -----
include mk/mcu.mk

format:
	clang-format -i firmware/*.[ch] hal/*.[ch] hal/linux/*.[ch] cmd/*.c tests/*.[ch] tests/*/*.[ch]

clean:
	rm -rf $(OUT)

-include $(shell find $(OUT) -path $(OUT)/fresh -prune -o -name '*.d' -print 2>/dev/null)
