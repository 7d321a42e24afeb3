# Convenience front end over CMake. `make demo` and `make test` are the README's Quick start.
BUILD ?= build
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?= -DCMAKE_BUILD_TYPE=Release -DNRT_WERROR=ON

.PHONY: all configure build test test-unit demo bench clean

all: build

configure:
	cmake -S . -B $(BUILD) $(CMAKE_FLAGS)

build: configure
	cmake --build $(BUILD) -j$(JOBS)

# The whole test suite: unit tests, tool tests and the reduced accuracy suite with floors.
test: build
	ctest --test-dir $(BUILD) --output-on-failure -j$(JOBS)

# Unit tests only (fast inner loop).
test-unit: build
	ctest --test-dir $(BUILD) --output-on-failure -j$(JOBS) -L unit

# The main job on the bundled sample.
demo: build
	bash scripts/demo.sh $(BUILD)

# The full benchmark suite (minutes); see README "Benchmarks".
bench: build
	bash scripts/run-benchmarks.sh $(BUILD)

clean:
	rm -rf $(BUILD)
