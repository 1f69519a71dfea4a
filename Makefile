# heeltoe: `make walk` and `make test` are all a user needs; both build .venv on first use.
PYTHON ?= python3.11
VENV   ?= .venv
PY     := $(VENV)/bin/python
PKGS   := heeltoe_model heeltoe_msgs_py heeltoe_planner heeltoe_controller heeltoe_sim heeltoe_walk
STAMP  := $(VENV)/.heeltoe-stamp
SETUPS := $(foreach p,$(PKGS),src/$(p)/setup.py src/$(p)/setup.cfg src/$(p)/package.xml)
PYTEST_ARGS ?=
WALK_ARGS ?=

.PHONY: venv test test-fast walk bench figures lint clean

venv: $(STAMP)

$(STAMP): requirements.txt requirements-dev.txt constraints.txt $(SETUPS) tools/ament_layout.py
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found (heeltoe needs Python 3.11: pybullet 3.2.7 and the Jazzy wheels are cp311); set PYTHON=..."; exit 2; }
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q -r requirements-dev.txt -c constraints.txt
	$(PY) -m pip install -q --no-deps --no-build-isolation $(foreach p,$(PKGS),-e src/$(p))
	$(PY) tools/ament_layout.py $(VENV)
	@touch $(STAMP)

# three workers (pytest-xdist): a lockstep walk keeps about one core busy (sim and controller take
# turns, and a walk spends seconds starting nodes and reading its bag on one core), so three files'
# walks share the 2-core machine (2026-12-25, loaded: 8.8 min with 3, 10.3 with 2, 17.1 with
# one process); `--dist loadfile` keeps a file's
# module-scoped walks on one worker, `--no-loadscope-reorder` keeps test/conftest.py's order (the
# longest files first). TEST_WORKERS=0 runs in one process.
TEST_WORKERS ?= 3
test: $(STAMP)
	$(PY) -m pytest test $(if $(filter 0,$(TEST_WORKERS)),,-n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder) $(PYTEST_ARGS)

# the edit loop: the unit tests of every package's ROS-free core (no node processes, no DDS;
# test_layout starts nodes and runs colcon, so it stays in `make test`; property-based tests with a
# quarter of their examples, see test/conftest.py)
FAST_TESTS := test/heeltoe_model test/heeltoe_msgs_py test/heeltoe_planner test/heeltoe_controller test/heeltoe_sim test/heeltoe_walk
test-fast: $(STAMP)
	HEELTOE_TEST_FAST=1 $(PY) -m pytest $(FAST_TESTS) --ignore=test/heeltoe_msgs_py/test_layout.py -q $(PYTEST_ARGS)

walk: $(STAMP)
	$(PY) walk.py $(WALK_ARGS)

BENCH_STAMP := $(VENV)/.heeltoe-bench-stamp

$(BENCH_STAMP): $(STAMP) requirements-bench.txt
	$(PY) -m pip install -q -r requirements-bench.txt -c constraints.txt
	@touch $(BENCH_STAMP)

bench: $(BENCH_STAMP)
	$(PY) bench/run.py $(BENCH_ARGS)

figures: $(STAMP)
	$(PY) -m heeltoe_planner.figures --out figures

# ruff (src, walk.py, tools, bench, test) + mypy (all but test), configured in pyproject.toml; not part of `make test`.
LINT_PATHS := src walk.py tools bench
RUFF_PATHS := $(LINT_PATHS) test

lint: $(STAMP)
	$(VENV)/bin/ruff check $(RUFF_PATHS)
	$(PY) -m mypy $(LINT_PATHS)

clean:
	rm -rf $(VENV) build install log runs/*/ .pytest_cache
