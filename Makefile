# Two entry points: `make demo` (the main job) and `make test` (the suite).
# Each creates .venv when missing, installs the package into it and installs
# libosmesa6 through apt when the shared library is absent (sessions run as root).
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= osmesa
export PYOPENGL_PLATFORM ?= osmesa

.PHONY: demo test lint bench clean osmesa venv

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

osmesa:
	@if ! ldconfig -p | grep -q libOSMesa.so; then \
		echo "installing libosmesa6 (apt)"; \
		(apt-get update -qq || true) && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libosmesa6 >/dev/null; \
	fi

demo: venv osmesa
	$(VENV)/bin/twin compare --world worlds/paper_workshop.yaml --seed 1 --out renders/demo

test: venv osmesa
	$(VENV)/bin/ruff check twin tests scripts
	$(VENV)/bin/mypy
	$(VENV)/bin/pytest -q

bench: venv osmesa
	for s in scripts/bench_*.py; do $(PY) $$s || exit 1; done

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache
