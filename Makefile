# regait: two commands do all set-up on a fresh Debian 12 machine.
#   make run    install missing packages, build, run the demonstration
#   make test   install missing packages, build, run the whole test suite
# SANITIZE=1 builds with AddressSanitizer + UBSan, SANITIZE=thread with TSan.

SANITIZE ?=
JOBS     ?= $(shell nproc)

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

REGAIT := $(BUILD_DIR)/daemon/regait

.PHONY: all deps configure build run test bench clean

all: build

deps:
	@./packaging/install-deps.sh

$(BUILD_DIR)/build.ninja: | deps
	cmake -S . -B $(BUILD_DIR) -G Ninja $(CMAKE_ARGS)

configure: deps $(BUILD_DIR)/build.ninja

build: configure
	cmake --build $(BUILD_DIR) -j $(JOBS)

run: build
	./scripts/demo.sh $(REGAIT)

test: build
	cd $(BUILD_DIR) && ctest --output-on-failure -j $(JOBS)

bench: build
	./bench/run.sh $(BUILD_DIR)

clean:
	rm -rf build build-asan build-tsan
