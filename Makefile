# The two commands: `make demo` and `make test`. Each creates .venv and installs what is
# missing first (requirements.txt pinned; the packages of src/ in editable mode).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PACKAGES := src/rig_common src/rig_bag src/pendulum_sim src/rig_controllers src/aofc_controller src/reference_gen src/aofc_experiments src/rig_foxglove src/aofc_rig

.PHONY: demo test test-fast test-slow lint bench bench-bags soak-hour sweep study clean browser live-figures

$(STAMP): requirements.txt $(addsuffix /setup.py,$(PACKAGES)) Makefile
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -r requirements.txt
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps --use-pep517 $(addprefix -e ,$(PACKAGES))
	touch $(STAMP)

# The demo reproduces Section V through the node graph (every scenario in lockstep, each
# recorded to a bag) into a fresh folder, then studies 95 readings of the paper's open choices
# (two tasks of 48, one per core), then puts the paper's controller beside a PID and its own K(s)
# loop on the same scenarios (rig compare). The graph is reachable from this host only
# (rig sets LOCALHOST discovery unless --network), so that it neither sees nor disturbs other ROS 2 graphs.
demo: $(STAMP)
	$(eval OUT := out/paper-$(shell date +%Y%m%d-%H%M%S))
	$(BIN)/rig paper --out $(OUT)
	$(BIN)/rig bag info $(OUT)/bags/proposed
	$(BIN)/rig study --budget 95 --out $(OUT)/study
	$(BIN)/rig compare aofc pid dob --out $(OUT)/compare
	@echo "figures and metrics: $(OUT)"
	@echo "watch the rig live in Foxglove: $(BIN)/rig sim --mode realtime --duration 120 --live (docs/live-view.md)"

test: $(STAMP) browser
	$(BIN)/python -m pytest

# tests/viewer drives Lichtblick's web builds in Debian's Chromium (through Playwright, which
# downloads no browser of its own): installed here if missing, as root.
browser:
	@command -v chromium >/dev/null || { [ "$$(id -u)" = 0 ] || { echo "tests/viewer needs Debian's chromium: run make as root, or apt-get install chromium" >&2; exit 1; }; \
	  DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium || { apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium; }; }

# docs/figures/live_lichtblick-<version>.png: the live view in each Lichtblick build of tests/viewer
# (its apps and browser, aofc_rig.viewer_apps) at the end of a 60-s lockstep run (docs/live-view.md)
live-figures: $(STAMP) browser
	$(BIN)/python -m aofc_rig.live_figures

# The unit tier alone (no rclpy context, no executables): under a minute.
test-fast: $(STAMP)
	$(BIN)/python -m pytest tests/unit

# TESTS (default: every test) on a machine of a quarter of this one's speed: tests/slow_machine.sh, a cgroup
# with a CPU quota and a real-time budget (root); not part of `make test`. E.g. `make test-slow TESTS=tests/system`
TESTS ?= tests
test-slow: $(STAMP)
	tests/slow_machine.sh --measure $(BIN)/python -m pytest $(TESTS)

lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP)
	$(BIN)/rig bench

# every rig bag tool's time, messages/s and peak RSS on synthetic bags of 0.2 M and 2 M messages (docs/bags.md)
bench-bags: $(STAMP)
	$(BIN)/python -m aofc_rig.bench.bags

# an hour of the realtime loop recorded (zstd_fast, 1-GB files), then every rig bag tool on the bag; not part of the suite
soak-hour: $(STAMP)
	$(BIN)/rig bench --soak --duration 3600 --record out/soak-hour/bag

sweep: $(STAMP)
	$(BIN)/rig sweep --runs 100

study: $(STAMP)
	$(BIN)/rig study --out out/study

clean:
	rm -rf $(VENV) out ros_ws/build ros_ws/install ros_ws/log
