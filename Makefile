# isofin-fx: set-up and the two everyday commands.  `make demo` runs the main job, `make test` the test suite;
# both run `make setup` first, which is idempotent (a stamp file records a finished set-up).
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.isofin-setup-done
OUT    ?= out/network_biaxial

.PHONY: setup demo test bench study clean
setup: $(STAMP)

$(STAMP): pyproject.toml Makefile
	@if ! /usr/bin/python3 -c "import dolfinx, numba, scipy, pytest" 2>/dev/null; then \
	  echo "[setup] installing Debian packages (dolfinx, numba, scipy, pytest, offscreen GL)"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
	    python3-dolfinx-real python3-numba python3-scipy python3-pytest python3-venv \
	    xvfb libgl1 libosmesa6 libegl1 openmpi-bin > /dev/null; fi
	@test -x $(PY) || /usr/bin/python3 -m venv --system-site-packages $(VENV)
	@/usr/bin/python3 -c "import numpy; print('numpy==' + numpy.__version__)" > $(VENV)/constraints.txt
	$(PY) -m pip install -q -c $(VENV)/constraints.txt -e '.[plot,test]'
	@touch $(STAMP)

demo: setup
	$(PY) demos/demo_network_biaxial.py --out $(OUT)

test: setup
	$(PY) -m pytest -q -x -p no:cacheprovider

study: setup
	NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 $(PY) demos/demo_work_precision.py --out out/study

bench: setup
	$(PY) -m pytest -q tests/benchmarks --benchmark-enable --benchmark-json=out/benchmarks.json -o addopts=""

# API reference from the docstrings (pdoc, offline HTML) into out/docs/api; the user guide is docs/*.md.
.PHONY: docs
docs: setup
	$(PY) -m pip install -q -c $(VENV)/constraints.txt -e '.[docs]'
	$(PY) -m pdoc --docformat numpy -o out/docs/api isofin_fx
	@echo "API reference: out/docs/api/index.html; user guide: docs/index.md"

clean:
	rm -rf $(VENV) out
