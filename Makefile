# Two commands a fresh machine needs: `make demo` and `make test` (see README.md).
# Everything else here is what they are built from.

PYTHON ?= python3.11
VENV := .venv
VENV42 := .venv-bpy42
# The pins Blender 4.2-5.0 can load (opencv 4.12+ needs numpy 2, which Blender 4.x lacks).
# pytest-xdist, pycolmap, nkparser and jsonschema are for the tests only (xdist spreads the suite over the
# cores: scripts/run-tests; COLMAP reads our export itself; a public .nk parser reads our Nuke scripts;
# OpenTrackIO's schema checks our samples); scripts/build-extension never ships them.
PINS := numpy==1.26.4 scipy==1.15.3 opencv-python-headless==4.11.0.86 pytest pytest-xdist==3.9.0 pycolmap==4.2.1 nkparser==0.3.0 jsonschema==4.26.0
BPY_50 := bpy==5.0.1
BPY_42 := bpy==4.2.23
# Python 3.13 with numpy 2 (Blender 5.1+, distro builds): the code must run there too. Empty if absent.
PYTHON313 ?= $(shell scripts/find-python 3.13)
VENV313 := .venv-py313
PINS_313 := "numpy>=2,<3" "scipy>=1.15,<1.16" opencv-python-headless==4.11.0.86 pytest pytest-xdist==3.9.0 pycolmap==4.2.1 nkparser==0.3.0 jsonschema==4.26.0
DEMO_OUT ?= out/demo.blend
# Test workers (pytest-xdist): the machine's cores, at most 4; scripts/run-tests reads the same variable.
ZHANG_CALIB_TEST_WORKERS ?= $(shell n=$$(nproc); [ $$n -gt 4 ] && n=4; echo $$n)

.PHONY: venv demo test test-fast build

# The main environment: Python 3.11, the pins, and Blender 5.0.1 as a module.
$(VENV)/.installed: Makefile
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --upgrade --quiet pip
	$(VENV)/bin/pip install --quiet $(PINS) $(BPY_50)
	# The package itself, editable: `python -m zhang_calib` and `zhang-calib` then work from any folder.
	$(VENV)/bin/pip install --quiet --no-deps -e .
	touch $@

# A second environment with Blender 4.2 LTS, for the Blender tests only.
$(VENV42)/.installed: Makefile
	$(PYTHON) -m venv $(VENV42)
	$(VENV42)/bin/pip install --upgrade --quiet pip
	$(VENV42)/bin/pip install --quiet $(PINS) $(BPY_42)
	touch $@

# Python 3.13 and numpy 2, for the tests that need no Blender; skipped (and said so) without Python 3.13.
$(VENV313)/.installed: Makefile
	@if [ -z "$(PYTHON313)" ]; then echo "no python3.13 found: the numpy 2 tests will be reported as skipped"; else \
		$(PYTHON313) -m venv $(VENV313) && \
		$(VENV313)/bin/pip install --upgrade --quiet pip && \
		$(VENV313)/bin/pip install --quiet $(PINS_313) && touch $@; fi

venv: $(VENV)/.installed $(VENV42)/.installed $(VENV313)/.installed

# Calibrate the bundled sample photos and write a .blend with the cameras and the distortion set-up.
demo: $(VENV)/.installed
	mkdir -p $(dir $(DEMO_OUT))
	$(VENV)/bin/python -m zhang_calib blend tests/data/opencv-left --pattern chessboard \
		--cols 9 --rows 6 --square 25mm --out $(DEMO_OUT)

# The whole suite: core and detection, then the Blender tests in 5.0.1 and in 4.2 LTS.
test: venv
	ZHANG_CALIB_TEST_WORKERS=$(ZHANG_CALIB_TEST_WORKERS) scripts/run-tests

# While working: every test not marked slow (no renders, Monte Carlos, real Blender or signals under load),
# bpy 5.0.1 only. docs/architecture.md says what the marks mean.
test-fast: $(VENV)/.installed
	OPENBLAS_NUM_THREADS=$${OPENBLAS_NUM_THREADS:-1} $(VENV)/bin/python -m pytest tests --ignore=tests/install \
		--ignore=tests/real_blender -m "not slow" -q -n $(ZHANG_CALIB_TEST_WORKERS) --dist loadfile

# The installable extension zips, one per platform, in dist/ (wheels cached in wheels/).
build: $(VENV)/.installed
	$(VENV)/bin/python scripts/build-extension
