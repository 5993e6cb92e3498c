# The two commands of the README.  Each makes .venv if missing, installs the
# package with its dev and dask extras, and checks the one system library Open3D needs.
VENV   ?= .venv
PYTHON ?= python3
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.leafnbv-installed
OUT    ?= runs/demo
VALIDATION ?= runs/validation
SHOTS  ?= runs/screenshots

.PHONY: demo test test-fast test-interop bench syslibs clean screenshots viewer-syslibs

demo: $(STAMP)
	$(VENV)/bin/leafnbv run scenarios/demo.toml --out $(OUT)

# The suite on every core and one more (pytest-xdist; JOBS=0 runs it in this one process), the 25 slowest tests listed at the end.
# One worker more than the machine has cores: many tests wait on sockets, subprocesses and a vehicle's clock
# (658-660 tests with 3 workers on 2 cores, on 2026-12-25: 2 min 50 s - 3 min 40 s over seventeen runs, four under 3 min,
# 320-355 CPU-s.  OMP_NUM_THREADS=1 (Open3D's and OpenBLAS's threads off) took 3 min 47 s against 3 min 11 s
# beside it: their threads fill the cores while a worker waits.  4 workers
# measured the same as 3 within the host's noise (3 min 4-21 s against 3 min 2-14 s, on an earlier tree); on
# an older tree, 2 workers were 31 % slower.)
JOBS ?= $(shell echo $$(( $$(nproc 2>/dev/null || echo 1) + 1 )))
# Bytecode is written even where the environment says not to (PYTHONDONTWRITEBYTECODE): the three workers and
# the tests' ~45 subprocesses otherwise compile leafnbv and re-rewrite every test module's asserts each time
# (collection alone: 3.6 -> 1.7 CPU-s a worker).  __pycache__/ is git-ignored.
TESTENV := env -u PYTHONDONTWRITEBYTECODE
test: $(STAMP)
	$(TESTENV) $(PY) -m pytest -q -n $(JOBS) --dist worksteal --durations=25

# The edit-test loop: everything but the tests marked slow (missions, grids, subprocesses) or interop.
test-fast: $(STAMP)
	$(TESTENV) $(PY) -m pytest -q -n $(JOBS) --dist worksteal -m "not slow and not interop"

# The tests against real ground stations (MAVSDK, MAVProxy) and MAVSDK's server plugins, alone; they are
# part of `make test` too.  REPEAT=20 runs them 20 times in a row.
REPEAT ?= 1
test-interop: $(STAMP)
	@for i in $$(seq $(REPEAT)); do \
	  $(PY) -m pytest -q tests/scenarios/mavlink/test_mavsdk_interop.py \
	    tests/scenarios/mavlink/test_mavproxy_interop.py tests/scenarios/mavlink/test_mavlink_serve.py || exit 1; \
	done

bench: $(STAMP)
	$(PY) benchmarks/bench_plant.py

# The demo's and the validation's recordings opened in the real Rerun viewer, headless (Xvfb and
# Mesa's software Vulkan), screenshots into $(SHOTS): what a person sees on opening them.
screenshots: viewer-syslibs $(STAMP)
	$(VENV)/bin/leafnbv run scenarios/demo.toml --out $(OUT)
	$(VENV)/bin/leafnbv validate-visibility assets/plant_A2_20220620_a.xyz --out $(VALIDATION) \
	  --rrd $(VALIDATION)/validation.rrd --no-planner
	$(PY) -m leafnbv.scenarios.viz.screenshots $(OUT)/mission.rrd $(VALIDATION)/validation.rrd --out $(SHOTS)

# The headless viewer needs an X server without a display (xvfb) and a Vulkan driver (lavapipe).
viewer-syslibs:
	@if command -v Xvfb >/dev/null 2>&1 && ls /usr/share/vulkan/icd.d/lvp_icd.*.json >/dev/null 2>&1; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	  echo "installing xvfb and mesa-vulkan-drivers (the headless viewer)"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq xvfb mesa-vulkan-drivers >/dev/null; \
	else \
	  echo "the headless viewer needs Xvfb and Mesa's Vulkan driver: install them (Debian/Ubuntu: sudo apt-get install xvfb mesa-vulkan-drivers), then run make screenshots again"; exit 1; \
	fi

$(STAMP): pyproject.toml | syslibs
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[dev,dask]'
	@# MAVProxy for the interoperability tests, without the VTK / OpenCV / wxPython it lists for its GUI
	@# modules: its default modules import only pymavlink, pyserial and numpy
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps 'mavproxy==1.8.75' 'pyserial>=3.5'
	@touch $(STAMP)

# Open3D links against libusb-1.0 (Debian/Ubuntu package libusb-1.0-0).
syslibs:
	@if (ldconfig -p 2>/dev/null || /sbin/ldconfig -p 2>/dev/null) | grep -q 'libusb-1.0.so.0'; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	  echo "installing libusb-1.0-0 (needed by Open3D)"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libusb-1.0-0 >/dev/null; \
	else \
	  echo "Open3D needs the system library libusb-1.0: install it (Debian/Ubuntu: sudo apt-get install libusb-1.0-0), then run make again"; exit 1; \
	fi

clean:
	rm -rf $(VENV) runs .pytest_cache .hypothesis *.egg-info
