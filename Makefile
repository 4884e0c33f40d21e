# Two entry points: `make demo` (the main job) and `make test` (the suite).
# Each creates .venv when missing, installs the package into it and installs
# libosmesa6 through apt when the shared library is absent (sessions run as root).
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= osmesa
export PYOPENGL_PLATFORM ?= osmesa

WORLD := worlds/paper_workshop.yaml
TWIN := $(VENV)/bin/twin

.PHONY: demo demo-fast demo-house demo-house-plan test bench clean osmesa venv lock

venv: $(STAMP)

# Installs the exact versions of requirements.lock (hash-checked, no resolver), then the package
# itself without dependencies; `pip check` proves the lock is complete.
$(STAMP): pyproject.toml requirements.lock
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --require-hashes --no-deps -r requirements.lock
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	$(PY) -m pip check
	touch $(STAMP)

# Regenerates requirements.lock from pyproject.toml (package + dev extra) and requirements-build.in
# with uv (pinned below); then rerun `make test` and `make demo` and update the README's figures.
UV_VERSION := 0.13.8
TOOLS := .venv-tools
lock:
	test -x $(TOOLS)/bin/uv || (python3 -m venv $(TOOLS) && $(TOOLS)/bin/pip install --quiet uv==$(UV_VERSION))
	$(TOOLS)/bin/uv pip compile pyproject.toml requirements-build.in --extra dev --generate-hashes \
		--universal --python-version 3.11 $(UPGRADE) -o requirements.lock

osmesa:
	@if ! ldconfig -p | grep -q libOSMesa.so; then \
		echo "installing libosmesa6 (apt)"; \
		(apt-get update -qq || true) && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libosmesa6 >/dev/null; \
	fi

# The main job: survey -> initial and optimized map -> the full-fidelity closed-loop mission
# with each map (2 x 3600 beams at 50 Hz, real arm printing) -> tables, plots, MP4, stills.
# Then the spread: 8 independent draws (seeds 0-7: survey, noise, robot) of the compare at
# REDUCED settings (fast printing, 720 beams at 10 Hz; full fidelity x 8 would take hours),
# each draw under renders/demo-runs/run_<i>/, means with 95 % t intervals in its summary.json;
# then the same draws with online map refinement (--refine-map, docs/slam.md) and `twin regress`
# of the two (exit 1 if refinement made an error or the printed count worse; the initial map's
# reduction by the optimized one is left out: refinement brings both maps to the same place).
demo: venv osmesa
	$(TWIN) render --world $(WORLD) --camera perspective --printed none --out renders/overview.png
	$(TWIN) render --world $(WORLD) --camera top --printed all --out renders/top_all_printed.png
	$(TWIN) compare --world $(WORLD) --seed 1 --video --stills S1,S8,S15 --out renders/demo
	$(TWIN) compare --world $(WORLD) --seed 0 --runs 8 --fast --samples 720 --scan-rate 10 \
		--out renders/demo-runs
	$(TWIN) compare --world $(WORLD) --seed 0 --runs 8 --fast --samples 720 --scan-rate 10 \
		--refine-map --out renders/demo-runs-refined
	$(TWIN) regress renders/demo-runs renders/demo-runs-refined \
		--metric mean_error_m,max_error_m,n_printed,map_error_m

# A quick look: reduced scans, whole layers at once, the video at 10 frames per second (OSMesa
# rendering is most of the wall time; at the default 25 fps it was 40 % of this target).
# Timings: README, "make demo-fast".
demo-fast: venv osmesa
	$(TWIN) compare --world $(WORLD) --seed 1 --fast --samples 720 --scan-rate 10 --video \
		--fps 10 --out renders/demo-fast

# The flagship: the FZK-Haus ground floor (shared/data/ifc, found through TWIN_SHARED or the
# parent directories) imported, print planned, reflectors placed (default ring + inside; the
# layout planner hooks in at twin/building/reflectors.py), surveyed, then the closed-loop
# mission with video and the station report, plus the reflectors in view as the house rises.
# HOUSE_RUN is the mission's fidelity: the default is the reduced one (fast printing, 1440 beams
# at 10 Hz, about 7 min under load: at 720 beams an 8 cm reflector is seen only to ~4.6 m and
# S24 keeps 2 in view); `make demo-house HOUSE_RUN=` runs full fidelity (77 min here, README).
# The mission first drives its stations once refining the map (--mapping-lap, docs/slam.md):
# the survey's map alone leaves the first stations' protection level above DIN 18202.
HOUSE_DIR := renders/demo-house
HOUSE_RUN ?= --fast --samples 1440 --scan-rate 10
demo-house: venv osmesa
	$(TWIN) import --ifc "$$($(PY) -m twin.tools.shared ifc/AC20-FZK-Haus.ifc)" \
		--out $(HOUSE_DIR)/house.yaml
	$(TWIN) render --world $(HOUSE_DIR)/house.yaml --camera perspective --printed all \
		--out $(HOUSE_DIR)/house_printed.png
	$(TWIN) map --world $(HOUSE_DIR)/house.yaml --seed 1 --out $(HOUSE_DIR)/map.yaml
	$(PY) scripts/house_view.py $(HOUSE_DIR)/house.yaml $(HOUSE_DIR)
	$(TWIN) run --world $(HOUSE_DIR)/house.yaml --map $(HOUSE_DIR)/map.yaml \
		--map-source optimized --seed 1 $(HOUSE_RUN) --mapping-lap --video --camera top \
		--stills S5,S19 --out $(HOUSE_DIR)/run

# The FZK-Haus's reflectors planned (issue 29, item 4): the import's plan spec (a band outside,
# the walls' faces inside), `twin plan-layout` for the reduced missions' 1440 beams with its
# default verification (reduced missions over survey seeds 0 and 1, the planned layout beside
# the house's own; report.json says "verified"), then the planned world surveyed as the plan
# says and its reduced mission. About 28 min on the shared 2-core machine. README, "An imported
# building's layout".
PLAN_DIR := renders/demo-house-plan
demo-house-plan: venv osmesa
	$(TWIN) import --ifc "$$($(PY) -m twin.tools.shared ifc/AC20-FZK-Haus.ifc)" \
		--out $(PLAN_DIR)/house.yaml --plan-spec $(PLAN_DIR)/spec.yaml
	$(TWIN) plan-layout --world $(PLAN_DIR)/house.yaml --spec $(PLAN_DIR)/spec.yaml \
		--samples 1440 --no-progress --out $(PLAN_DIR)/plan
	$(TWIN) map --world $(PLAN_DIR)/plan/world.yaml --seed 1 --out $(PLAN_DIR)/plan/map.yaml
	$(TWIN) run --world $(PLAN_DIR)/plan/world.yaml --map $(PLAN_DIR)/plan/map.yaml \
		--map-source optimized --seed 1 --fast --samples 1440 --scan-rate 10 \
		--out $(PLAN_DIR)/plan/mission

# The suite, then its numeric part (goldens, determinism, replay: marker `numeric`) again as on
# another host: numpy's kernels above its baseline disabled (scripts/npy_other_host.py names
# them, on x86-64 and arm64 alike). OPENBLAS_CORETYPE is never set: the tolerances cover BLAS.
test: venv osmesa
	$(VENV)/bin/ruff check twin tests scripts
	$(VENV)/bin/mypy
	$(VENV)/bin/pytest -q
	NPY_DISABLE_CPU_FEATURES="$$($(PY) scripts/npy_other_host.py)" \
		$(VENV)/bin/pytest -q -m "numeric and not slow"

bench: venv osmesa
	for s in scripts/bench_*.py; do $(PY) $$s || exit 1; done

clean:
	rm -rf $(VENV) $(TOOLS) .pytest_cache .mypy_cache .ruff_cache
