# regait: two commands do all set-up on a fresh Debian 12 machine.
#   make run    install missing packages, build, run the demonstration
#   make test   install missing packages, build, run the whole test suite
# SANITIZE=1 builds with AddressSanitizer + UBSan, SANITIZE=thread with TSan.
#   make install    the binary, systemd unit, default config, API token and models
#                   (PREFIX=/usr/local, DESTDIR= for staging; README "Install on a robot")
#   make uninstall  removes what install put there, keeps /etc/regait and /var/lib/regait
#   make fuzz       libFuzzer targets (fuzz/), built with clang in build-fuzz/, each run
#                   FUZZ_SECONDS (120) or FUZZ_RUNS executions at nice 10;
#                   installs clang if missing

SANITIZE ?=
JOBS     ?= $(shell nproc)
PREFIX   ?= /usr/local
DESTDIR  ?=

ifeq ($(SANITIZE),1)
  BUILD_DIR := build-asan
  CMAKE_ARGS := -DREGAIT_SANITIZE=address -DREGAIT_BENCH=OFF
else ifeq ($(SANITIZE),thread)
  BUILD_DIR := build-tsan
  CMAKE_ARGS := -DREGAIT_SANITIZE=thread -DREGAIT_BENCH=OFF
else
  BUILD_DIR := build
  CMAKE_ARGS :=
endif

REGAIT := $(BUILD_DIR)/regait

.PHONY: all deps configure build run test bench clean install uninstall fuzz

all: build

deps:
	@./packaging/install-deps.sh

$(BUILD_DIR)/build.ninja: | deps
	cmake -S . -B $(BUILD_DIR) -G Ninja $(CMAKE_ARGS)

configure: deps $(BUILD_DIR)/build.ninja

build: configure
	cmake --build $(BUILD_DIR) -j $(JOBS)

# The demonstration: a 3-minute evolution (progress every second), then the best genome
# replayed, next to the hand-made gait it has to beat.
DEMO_DIR ?= runs/demo
DEMO_MINUTES ?= 3
DAEMON_RUN_FOR ?= 120
run: build
	$(REGAIT) evolve --seed 1 --minutes $(DEMO_MINUTES) --out $(DEMO_DIR) --archive $(DEMO_DIR)/archive.db
	@echo "--- the best evolved genome ($(DEMO_DIR)/best.genome), replayed for 20 s:"
	$(REGAIT) replay $(DEMO_DIR)/best.genome
	@echo "--- the hand-made static gait (models/gaits/elvina-static.gait), for comparison:"
	$(REGAIT) replay --gait models/gaits/elvina-static.gait
	@echo "--- the daemon on the simulated robot (SimHal), with the better of the archive's best and"
	@echo "    models/genomes/start.genome (an evolved walker); knee_l:locked injected after 20 s, then"
	@echo "    diagnosis, the shipped repertoire's walker for a locked knee from the next tick on, and"
	@echo "    recovery by evolution on the damaged model (docs/daemon.md); walked_m in the summary lines"
	@echo "    is the simulated robot's distance;"
	@echo "    stops after $(DAEMON_RUN_FOR) s, Ctrl-C stops it too:"
	@# the API token the daemon reads from next to the archive (docs/api.md), made here so it can be shown
	@test -s $(DEMO_DIR)/api.token || (umask 077; od -An -N32 -tx1 /dev/urandom | tr -d ' \n' > $(DEMO_DIR)/api.token; echo >> $(DEMO_DIR)/api.token)
	@echo "    dashboard and API: http://127.0.0.1:8080/ (docs/api.md); token for PUT/POST/DELETE:"
	@echo "    Authorization: Bearer $$(cat $(DEMO_DIR)/api.token)"
	$(REGAIT) daemon --archive $(DEMO_DIR)/archive.db --inject knee_l:locked --inject-after 20 --run-for $(DAEMON_RUN_FOR)

test: build
	cd $(BUILD_DIR) && ctest --output-on-failure -j $(JOBS)

bench: build
	./bench/run.sh $(BUILD_DIR)

# The prefix is compiled in (where the installed binary finds its models), so install
# configures the build directory with it and rebuilds what depends on it.
install: configure
	cmake -S . -B $(BUILD_DIR) -DCMAKE_INSTALL_PREFIX=$(PREFIX) >/dev/null
	cmake --build $(BUILD_DIR) -j $(JOBS) --target regait
	DESTDIR=$(DESTDIR) cmake --install $(BUILD_DIR)
	@echo "--- installed under $(DESTDIR)$(PREFIX); next: systemctl daemon-reload && systemctl enable --now regait"
	@echo "    logs: journalctl -u regait; API token: /etc/regait/api.token (root:regait 0640)"

# The parsers under libFuzzer (docs/performance.md, "Fuzzing"): a separate clang build in
# build-fuzz/ (fuzz/CMakeLists.txt), not part of the gcc build above.
FUZZ_SECONDS ?=
FUZZ_RUNS ?=
fuzz:
	@./packaging/install-deps.sh fuzz
	FUZZ_SECONDS=$(FUZZ_SECONDS) FUZZ_RUNS=$(FUZZ_RUNS) FUZZ_JOBS=$(JOBS) ./fuzz/run.sh

uninstall:
	DESTDIR=$(DESTDIR) ./packaging/uninstall.sh $(BUILD_DIR)

clean:
	rm -rf build build-asan build-tsan build-fuzz
