# Vind — set-up and checks. `make demo` and `make test` do all the set-up on a fresh machine.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
PY     := $(BIN)/python
PIP    := $(PY) -m pip --disable-pip-version-check -q

.PHONY: demo test lint typecheck unit venv dev proto proto-check deps-system bench clean

$(BIN)/activate:
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --upgrade pip

# the runtime install with plotting (re-done when the project metadata changes)
$(VENV)/.installed: pyproject.toml | $(BIN)/activate
	$(PIP) install -e '.[plot]'
	touch $@

# the development install: linters, type checker, test tools, reference libraries
$(VENV)/.installed-dev: pyproject.toml | $(BIN)/activate
	$(PIP) install -e '.[dev]'
	touch $@ $(VENV)/.installed

venv: $(VENV)/.installed
dev: $(VENV)/.installed-dev

demo: $(VENV)/.installed
	$(BIN)/vind demo

lint: dev
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

typecheck: dev
	$(BIN)/mypy

unit: dev
	$(BIN)/pytest -n 2 --dist loadgroup --durations=15

test: lint typecheck unit

# regenerate the committed protobuf code with the pinned generator (grpcio-tools, mypy-protobuf)
proto: dev
	$(PY) scripts/gen_proto.py

proto-check: dev
	$(PY) scripts/gen_proto.py --check

bench: dev
	$(PY) -m benchmarks --json $(VENV)/bench.json
	$(PY) benchmarks/results_speed.py --from $(VENV)/bench.json
	mkdir -p docs/figures
	$(PY) benchmarks/results_euroc.py --plot docs/figures/results_euroc.png
	$(PY) benchmarks/results_calibration.py --figures docs/figures
	$(PY) benchmarks/results_ranges.py
	$(PY) benchmarks/results_rl.py
	$(PY) benchmarks/bench_attitude.py --plot docs/figures/results_broad.png

# Debian packages that some tests need; idempotent; run as root (CI does). Without them those
# tests skip with a stated reason.
SYSTEM_PACKAGES := iproute2 nftables graphviz socat chromium octave octave-zeromq \
	ros-core python3-rospy python3-geometry-msgs python3-sensor-msgs python3-nav-msgs \
	python3-tf2-msgs python3-rosbag python3-zmq
deps-system:
	@missing=""; for p in $(SYSTEM_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -z "$$missing" ]; then echo "deps-system: all present ($(SYSTEM_PACKAGES))"; \
	elif [ "$$(id -u)" != 0 ]; then echo "deps-system: need root to install:$$missing"; exit 1; \
	else apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing; fi

clean:
	rm -rf $(VENV) .mypy_cache .pytest_cache .ruff_cache build src/*.egg-info
