# The two commands of the README.  Each makes .venv if missing, installs the
# package with its dev and dask extras, and checks the one system library Open3D needs.
VENV   ?= .venv
PYTHON ?= python3
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.leafnbv-installed
OUT    ?= runs/demo

.PHONY: demo test bench syslibs clean

demo: $(STAMP)
	$(VENV)/bin/leafnbv run scenarios/demo.toml --out $(OUT)

test: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) benchmarks/bench_plant.py

$(STAMP): pyproject.toml | syslibs
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[dev,dask]'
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
