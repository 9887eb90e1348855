# isofin-fx: set-up and the two everyday commands.  `make demo` runs the main job, `make test` the test suite;
# both run `make setup` first, which is idempotent (a stamp file records a finished set-up).
# `make test-matrix` runs the suite on the dolfinx of other Debian releases, each in a chroot (root only;
# docs/install.md): MATRIX lists the suites, CHROOTS is where the chroots are kept, MIRROR the Debian mirror
# (default: the host's).
VENV    := .venv
PY      := $(VENV)/bin/python
STAMP   := $(VENV)/.isofin-setup-done
OUT     ?= out/network_biaxial
MATRIX  ?= trixie sid
CHROOTS ?= /var/cache/isofin-chroots
MIRROR  ?=

.PHONY: setup demo test test-matrix bench study clean
setup: $(STAMP)

# libosmesa6 (offscreen GL without EGL) only where Debian still has it: OSMesa left Mesa in 25.1 (Debian sid)
$(STAMP): pyproject.toml Makefile
	@if ! /usr/bin/python3 -c "import dolfinx, numba, scipy, pytest" 2>/dev/null; then \
	  echo "[setup] installing Debian packages (dolfinx, numba, scipy, pytest, offscreen GL)"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
	    python3-dolfinx-real python3-numba python3-scipy python3-pytest python3-venv \
	    xvfb libgl1 libegl1 openmpi-bin \
	    $$(apt-cache show libosmesa6 > /dev/null 2>&1 && echo libosmesa6) > /dev/null; fi
	@# OpenBLAS (single-threaded build) as the system BLAS: MUMPS's LDLT is faster with it, and the main job's
	@# stresses agree with the reference BLAS's to 3e-4 (docs/performance.md)
	@if ! ldconfig -p | grep -q 'libopenblas\.so\.0'; then \
	  echo "[setup] installing OpenBLAS (libopenblas0-serial)"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libopenblas0-serial > /dev/null; fi
	@test -x $(PY) || /usr/bin/python3 -m venv --system-site-packages $(VENV)
	@/usr/bin/python3 -c "import numpy; print('numpy==' + numpy.__version__)" > $(VENV)/constraints.txt
	$(PY) -m pip install -q -c $(VENV)/constraints.txt -e '.[plot,test,docs]'
	@touch $(STAMP)

demo: setup
	$(PY) demos/demo_network_biaxial.py --out $(OUT)

test: setup
	$(PY) -m pytest -q -x -p no:cacheprovider

test-matrix:
	CHROOTS='$(CHROOTS)' MIRROR='$(MIRROR)' .ci/matrix $(MATRIX)

study: setup
	NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 $(PY) demos/demo_work_precision.py --out out/study
	NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 $(PY) demos/demo_network_study.py --out out/network_study

bench: setup
	$(PY) -m pytest -q tests/benchmarks --benchmark-enable --benchmark-json=out/benchmarks.json -o addopts=""

# API reference from the docstrings (pdoc, offline HTML) into out/docs/api; the user guide is docs/*.md.
.PHONY: docs
docs: setup
	$(PY) -m pdoc --docformat numpy -o out/docs/api isofin_fx
	@echo "API reference: out/docs/api/index.html; user guide: docs/index.md"

clean:
	rm -rf $(VENV) out
