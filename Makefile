# posewatch — the two commands that do everything on a fresh Debian 12 machine:
#   make demo   install what is missing, build, run the main job on the embedded default, write the report
#   make test   install what is missing, build (Release, tests on), run the whole test suite
#   make watch  after make demo: `posewatch watch` on opencv-doc's real street video vtest.avi (README "Real video")
# Reliability (README "Reliability"; separate build folders, never part of `make test`):
#   make fuzz [FUZZ_SECONDS=20]   libFuzzer harnesses (clang, ASan+UBSan) over the committed corpora
#   make sanitize                 unit tests under ASan+UBSan, concurrency tests under TSan
#   make soak                     bench_soak: RSS over 100 000 online frames and a long score, docs/soak_rss.png
#   make ci-reliability           what .ci/run adds after make test: fuzz smoke + ASan parser tests and bad-input suite
# Shipping:
#   make package                  Debian packages posewatch, libposewatch-dev, python3-posewatch in build/packages/,
#                                 then lintian on them (README "Debian packages")
BUILD_DIR ?= build
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=

FUZZ_SECONDS ?= 20

.PHONY: all deps configure build test demo watch bench bench-distributed clean fuzz sanitize soak ci-reliability package

all: build

deps:
	@bash scripts/install-deps.sh

$(BUILD_DIR)/build.ninja:
	cmake -S . -B $(BUILD_DIR) -G Ninja -DCMAKE_BUILD_TYPE=Release -DPOSEWATCH_BUILD_TESTS=ON $(CMAKE_FLAGS)

configure: deps $(BUILD_DIR)/build.ninja

build: configure
	cmake --build $(BUILD_DIR) -j $(JOBS)

package: build
	POSEWATCH_DEPS_PACKAGE=1 bash scripts/install-deps.sh
	cd $(BUILD_DIR) && cpack -G DEB
	bash scripts/lint-packages.sh $(BUILD_DIR)/packages

test: build
	cd $(BUILD_DIR) && ctest --output-on-failure -j $(JOBS)

demo: build
	$(BUILD_DIR)/bin/posewatch demo $(DEMO_ARGS)

# The networks `make demo` trained (override with WATCH_ESTIMATOR= / WATCH_ATOM=); skipped without opencv-doc.
VTEST ?= /usr/share/doc/opencv-doc/examples/data/vtest.avi
WATCH_ESTIMATOR ?= out/demo/models/estimator.pt
WATCH_ATOM ?= out/demo/models/atom.pt
WATCH_OUT ?= out/watch
watch: build
	@if [ ! -f $(VTEST) ]; then echo "make watch: $(VTEST) is missing (apt install opencv-doc); skipped"; exit 0; fi; \
	if [ ! -f $(WATCH_ESTIMATOR) ] || [ ! -f $(WATCH_ATOM) ]; then \
	  echo "make watch: $(WATCH_ESTIMATOR) / $(WATCH_ATOM) missing: run make demo first (or set WATCH_ESTIMATOR=, WATCH_ATOM=)"; exit 1; fi; \
	$(BUILD_DIR)/bin/posewatch watch --video $(VTEST) --estimator $(WATCH_ESTIMATOR) --atom $(WATCH_ATOM) \
	  --seg bgsub --reject canny=0.9 --out $(WATCH_OUT) $(WATCH_ARGS)

bench: build
	@for b in $(BUILD_DIR)/bin/bench_*; do echo "== $$b"; $$b; done

# ATOM training throughput: one process against `posewatch launch --nproc 2` (README "Training on several machines").
bench-distributed: build
	bash bench/distributed_train.sh

fuzz:
	@POSEWATCH_DEPS_FUZZ=1 bash scripts/install-deps.sh
	FUZZ_SECONDS=$(FUZZ_SECONDS) bash scripts/run-fuzz.sh

sanitize: deps
	bash scripts/run-sanitize.sh

ci-reliability:
	bash scripts/ci-reliability.sh

soak: build
	$(BUILD_DIR)/bin/bench_soak --csv $(BUILD_DIR)/soak_rss.csv --png docs/soak_rss.png

clean:
	rm -rf $(BUILD_DIR) build-fuzz build-asan build-tsan build-ci build-ci-torch
