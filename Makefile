# Entry points; see README.md.
CARGO ?= cargo
# Where cargo puts release binaries (honours CARGO_TARGET_DIR); exported for scripts/.
export BIN := $(or $(CARGO_TARGET_DIR),target)/release
SPECS := $(wildcard tables/specs/*.toml)
TABLES := $(patsubst tables/specs/%.toml,tables/%.bin,$(SPECS))

.PHONY: test check toolchain lint tables specs check-tables check-specs bench bench-compile demo sweep test-slurm fuzz mutation-test firmware-run c-example python python-test

## Everything CI runs (a fresh clone needs nothing else but rustup or a Rust toolchain).
## `cargo test` has built the binaries for the integration tests already; building them again
## per package would rebuild dependencies with that package's smaller feature set.
test: toolchain lint
	$(CARGO) test --workspace --release
	$(CARGO) build -p mpc-runtime --target thumbv7em-none-eabihf --release
	$(CARGO) build -p mpc-runtime --target thumbv7em-none-eabihf --release --features signature
	$(MAKE) firmware-run
	$(MAKE) c-example BUILD_BIN=true
	$(MAKE) python-test BUILD_BIN=true
	$(MAKE) check-specs check-tables BUILD_BIN=true

## The runtime on an emulated Cortex-M4F (QEMU netduinoplus2; qemu-system-arm is installed if
## missing, else this fails saying so): the firmware example's builds, then a check image per
## table whose every answer must equal the host's bit for bit, with instruction counts
## (docs/runtime.md, "On an emulated Cortex-M4F"; report in target/tmp/firmware-qemu/).
firmware-run:
	CARGO=$(CARGO) bash scripts/firmware/run.sh

## The C embedding of docs/runtime.md: examples/c/main.c compiled against `mpc-compile export-c`
## of two stored tables and run; every answer must equal `mpc-compile eval` at the same points
## (a C compiler is installed with apt-get if missing, else this fails saying so).
c-example:
	$(BUILD_BIN) mpc-compile
	bash examples/c/run.sh

## The Python package lpvmpc (docs/python.md). `python`: the wheel (maturin, abi3: one wheel for
## every CPython >= 3.9) built in target/wheels and installed into $(PYTHON) with pip (numpy comes
## with it). `python-test`: the wheel installed into target/python-venv (created with maturin,
## pytest, numpy and matplotlib from the package index), then pytest on python/tests, which
## compares with the mpc-compile binary. A missing python3, venv module or index fails in one line.
PYTHON ?= python3
python:
	@wheel=$$(PYTHON=$(PYTHON) bash python/build.sh --wheel) && \
	  $(PYTHON) -m pip install --force-reinstall --no-deps "$$wheel" && $(PYTHON) -m pip install "$$wheel" && \
	  echo "installed $$wheel into $(PYTHON)"

python-test:
	$(BUILD_BIN) mpc-compile
	PYTHON=$(PYTHON) bash python/build.sh >/dev/null
	MPC_COMPILE=$(BIN)/mpc-compile $(or $(CARGO_TARGET_DIR),target)/python-venv/bin/python -m pytest -q python/tests

## The quick loop while editing: formatting, clippy on every target (tests included) and the
## unit tests of the three libraries, in the release profile `make test` uses (so nothing is
## built twice; `-p` of one package would rebuild dependencies with its smaller feature set).
## `make test` stays the gate: it adds the integration tests (tests/it), the no_std builds and
## the stored-table checks.
check: toolchain
	$(CARGO) fmt --all --check
	$(CARGO) clippy --workspace --all-targets --release -- -D warnings
	$(CARGO) test --workspace --release --lib

## How check-specs and check-tables get their binary (`true` when `test` has built it).
BUILD_BIN ?= $(CARGO) build --release -p

## The components and the target rust-toolchain.toml names: rustup installs them only with a
## toolchain it downloads, so add them to an existing one (no download when already present).
toolchain:
	@if command -v rustup >/dev/null 2>&1; then \
	  rustup component add rustfmt clippy && rustup target add thumbv7em-none-eabihf; \
	else echo "rustup not found: rustfmt, clippy and the thumbv7em-none-eabihf target must be installed"; fi

## Release profile: the build scripts and proc macros it compiles are the ones `test` uses.
lint: toolchain
	$(CARGO) fmt --all --check
	$(CARGO) clippy --workspace --all-targets --release -- -D warnings

## Rebuild every stored table from its spec (the one command to update them).
tables:
	$(CARGO) build --release -p mpc-compile
	@for spec in $(SPECS); do \
	  name=$$(basename $$spec .toml); \
	  echo "build $$spec -> tables/$$name.bin"; \
	  bash scripts/build-table.sh $$spec tables/$$name.bin || exit 1; \
	done

## Regenerate the UR5 specs from the robot model (ur5-sim lpv-specs).
specs:
	$(CARGO) build --release -p ur5-sim
	$(BIN)/ur5-sim lpv-specs --out tables/specs

## The committed UR5 specs must equal the ones derived from the robot model now.
check-specs:
	$(BUILD_BIN) ur5-sim
	@tmp=$$(mktemp -d); $(BIN)/ur5-sim lpv-specs --out $$tmp >/dev/null; \
	  status=0; for f in $$tmp/*.toml; do \
	    if cmp -s $$f tables/specs/$$(basename $$f); then echo "ok       tables/specs/$$(basename $$f)"; \
	    else echo "CHANGED  tables/specs/$$(basename $$f) (run: make specs tables)"; diff $$f tables/specs/$$(basename $$f) | head -5; status=1; fi; \
	  done; rm -rf $$tmp; exit $$status

## Rebuild into a temporary directory and compare byte for byte with the stored tables.
check-tables:
	$(BUILD_BIN) mpc-compile
	bash scripts/check-tables.sh

## Builds as chained job arrays on a one-node Slurm started on this machine, compared with
## `build` byte for byte (installs slurm-wlm and munge if missing; root; not in `test`).
test-slurm:
	$(CARGO) build --release -p mpc-compile
	bash scripts/slurm/test.sh

## Mutation fuzzing of the runtime's parser and evaluator for FUZZ_SECONDS (default 60) on the
## corpus crates/mpc-runtime/fuzz/corpus/parse_eval, stable toolchain (docs/runtime.md; not in `test`).
FUZZ_SECONDS ?= 60
FUZZ_SEED ?= 1
fuzz:
	FUZZ_SECONDS=$(FUZZ_SECONDS) FUZZ_SEED=$(FUZZ_SEED) $(CARGO) test -p mpc-runtime --profile fuzz \
	  --test it -- --ignored --nocapture --exact fuzz_mutation::fuzz_mutation

## The standing mutation campaign of the table tools: MUTANTS CRC-fixed mutants of four tables
## (seed SEED), every tool run on each, the count table printed (docs/reliability.md; not in
## `test`, which runs its fixed-seed slice).
MUTANTS ?= 3000
SEED ?= 1
mutation-test:
	MUTANTS=$(MUTANTS) SEED=$(SEED) $(CARGO) test --release -p mpc-compile --test it \
	  -- --ignored --nocapture --exact mutation_campaign::long_campaign

bench:
	$(CARGO) bench -p mpc-compile -p mpc-runtime -p ur5-sim

## Compile times of the target-shape specs (crates/mpc-compile/benches/specs; long).
bench-compile:
	$(CARGO) build --release -p mpc-compile
	bash scripts/bench-compile.sh

## Build every table, run the UR5 comparison, write results/ (plots, summary).
demo:
	$(CARGO) build --release -p mpc-compile -p ur5-sim
	bash scripts/demo.sh

## N × Np sweep of the UR5 CASE 2 fast table (compiles 8 tables and runs each, 48 s as measured
## in docs/ur5.md §13; not in `test`).
sweep:
	$(CARGO) build --release -p mpc-compile -p ur5-sim
	$(BIN)/ur5-sim sweep --compiler $(BIN)/mpc-compile --out results/sweep
