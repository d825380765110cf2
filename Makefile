# Two commands do everything on a fresh Debian 12 machine:
#   make bench   - install what is missing, build, run the thesis sweep on lavapipe
#   make test    - install what is missing, build, run the test suite (validation layer on)
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
SOURCES := $(shell find native glsl hybrid_vk -type f -not -path '*/__pycache__/*') CMakeLists.txt pyproject.toml

.PHONY: setup bench bench-thesis test sanitize lint format clean

setup: $(STAMP)

$(STAMP): $(SOURCES) scripts/install-system-deps.sh
	./scripts/install-system-deps.sh
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q '.[dev]'
	touch $@

bench: setup
	MESA_SHADER_CACHE_DISABLE=true $(VENV)/bin/hybridvk bench --res 640x480 --steps 5 --out results

# The committed replication sweeps: all five thesis resolutions and both thesis modes with the
# raster primary (the hybrid); then primary rays, as the thesis traced them, where it published figures.
# The thesis's own rules: Moller-Trumbore and a fixed shadow-ray offset.
bench-thesis: setup
	MESA_SHADER_CACHE_DISABLE=true $(VENV)/bin/hybridvk bench --res thesis --steps 5 --accel none,spheres --sampler volume \
		--intersect mt --origin fixed --frames 5 --warmup 1 --compare-thesis --out results
	MESA_SHADER_CACHE_DISABLE=true $(VENV)/bin/hybridvk bench --res 320x240,640x480 --steps 5 --accel none,spheres --sampler volume \
		--primary ray --intersect mt --origin fixed --frames 5 --warmup 1 --compare-thesis --out results

# Two pytest workers (pytest-xdist): on 2 cores the suite took 0.43x the serial time (lavapipe
# compiles a pipeline on the calling thread; the other core idles meanwhile). More did not help there.
TEST_WORKERS ?= 2
test: setup
	$(VENV)/bin/pytest -q -n $(TEST_WORKERS)

# The native library under AddressSanitizer, LeakSanitizer and UBSan (build-asan/): 100 create ->
# render -> destroy cycles of tests/native/cycles.cpp, then the tests marked `sanitize` with it
# preloaded (only their files are collected: the others import libraries whose exit-time
# allocations LeakSanitizer would report).
SANITIZE_FILES = $(shell grep -rl 'pytest.mark.sanitize' tests --include='test_*.py')

sanitize: setup
	PY=$(PY) ./scripts/sanitize.sh -m sanitize $(SANITIZE_FILES)

lint: setup
	$(VENV)/bin/ruff check hybrid_vk tests scripts
	$(VENV)/bin/ruff format --check hybrid_vk tests scripts
	$(VENV)/bin/mypy
	clang-format --dry-run -Werror native/*.cpp native/*.hpp native/include/*.h tests/native/*.cpp

format: setup
	$(VENV)/bin/ruff format hybrid_vk tests scripts
	$(VENV)/bin/ruff check --fix hybrid_vk tests scripts
	clang-format -i native/*.cpp native/*.hpp native/include/*.h tests/native/*.cpp

clean:
	rm -rf build build-asan $(VENV)
