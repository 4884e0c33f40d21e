"""N independent draws of a compare (or of a run with one map) through the sweep executor.

Draw i uses seed S+i for everything random in it (the survey, the sensor noise, the robot's
imperfections), so draw i of ``twin compare --runs N --seed S`` is exactly
``twin compare --seed S+i``; its usual output goes to DIR/run_<i>/. The draws are tasks of the
sweep executor (:mod:`twin.sweep.executor`: local process pool by default, Ray with
``backend="ray"``), each stored in DIR/results.sqlite (:mod:`twin.sweep.store`) under a key
hashing the draw's parameters and seed: rerunning the same command after a kill skips every
draw stored ``ok`` and does the rest. A directory holding draws of other parameters (another
world, options or base seed) is refused.
"""

from __future__ import annotations

import hashlib
import shutil
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from twin.sweep.params import Run
from twin.sweep.params import run_key as _run_key
from twin.sweep.variants import digest

if TYPE_CHECKING:
    from twin.experiment.mission import MissionOptions
    from twin.mission.config import MissionConfig
    from twin.world import World

TARGET = "twin.experiment.draws:draw_task"
KINDS = ("compare", "run")
# options set per draw or for the whole call (not passed on), and options a draw takes that
# do not change its figures (kept out of the key: a rerun with --no-plots still resumes)
_PER_CALL = {"seed", "out", "runs", "workers", "backend", "address", "no_progress", "_run",
             "command", "resume"}
_NOT_FIGURES = {"plots", "video", "bag", "fps", "speedup", "width", "height", "camera",
                "stills"}


@dataclass(frozen=True)
class DrawPlan:
    kind: str  # "compare" | "run"
    out: Path
    seeds: tuple[int, ...]  # draw i -> seeds[i] = S + i
    options: dict[str, Any]  # the command's options (JSON-able), one set for every draw
    params: dict[str, Any]  # what decides a draw's figures (options + file digests)

    @property
    def digest(self) -> str:
        return digest({"params": self.params, "base_seed": self.seeds[0]})

    def run_dir(self, i: int) -> Path:
        return self.out / f"run_{i}"

    def runs(self) -> list[Run]:
        pk = digest(self.params)
        return [Run(i, 0, pk, _run_key(self.params, s), s, self.params)
                for i, s in enumerate(self.seeds)]


def _sha(path: str | None) -> str | None:
    return None if path is None else hashlib.sha256(Path(path).read_bytes()).hexdigest()


def plan_draws(kind: str, options: Mapping[str, Any]) -> DrawPlan:
    """The draws of a command's ``options`` (``vars(args)``, already checked by the command):
    seeds S..S+N-1."""
    if kind not in KINDS:
        raise ValueError(f"kind {kind!r} not in {KINDS}")
    opts = {k: v for k, v in sorted(options.items()) if k not in _PER_CALL}
    files = {"world_sha256": _sha(options["world"]),
             "calibration_sha256": _sha(options["calibration"]),
             "map_sha256": _sha(options.get("map"))}
    params = {"kind": kind, "options": {k: v for k, v in opts.items() if k not in _NOT_FIGURES},
              **files}
    seeds = tuple(int(options["seed"]) + i for i in range(int(options["runs"])))
    return DrawPlan(kind, Path(options["out"]), seeds, opts, params)


def tasks_of(plan: DrawPlan, runs: list[Run]) -> list[dict[str, Any]]:
    return [{"kind": "call", "target": TARGET, "run_key": r.run_key, "seed": r.seed,
             "payload": {"kind": plan.kind, "options": plan.options, "seed": r.seed,
                         "out": str(plan.run_dir(r.index))}} for r in runs]


def fresh_draw(payload: dict[str, Any]
               ) -> tuple[Path, dict[str, Any], MissionOptions, World, MissionConfig]:
    """A draw's empty output directory (one killed half-way starts afresh), its options (seed
    S+i, no video, no bag, no progress bar), world and mission configuration."""
    from twin.experiment.mission import MissionOptions, load_world_checked, mission_config

    out = Path(payload["out"])
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    options = {**payload["options"], "seed": int(payload["seed"]), "out": str(out),
               "no_progress": True, "video": False, "bag": None}
    opts = MissionOptions.of(options)
    world = load_world_checked(opts)
    return out, options, opts, world, mission_config(opts, world)


def draw_task(payload: dict[str, Any]) -> list[dict[str, Any]]:
    """One draw in a worker: the command's own path with seed S+i into DIR/run_<i>/. Its
    figures are the files it writes."""
    from twin.experiment.mission import run_map_mission

    out, options, opts, world, cfg = fresh_draw(payload)
    if payload["kind"] == "run":
        from twin.tools.mapfile import load_map, load_map_file

        run_map_mission(opts, world, load_map(options["map"], options["map_source"]), cfg, out,
                        options["map_source"], video=False, threads=False,
                        base=load_map_file(options["map"]))
        return []
    from twin.experiment.compare import run_compare

    run_compare(world, opts.seed, options["survey_sigma"], out,
                lambda name, lm, o, base: run_map_mission(opts, world, lm, cfg, o, name,
                                                          video=False, threads=False, base=base))
    if options.get("plots", True):
        from twin.mission.plots import make_plots

        make_plots(out, world)
    return []


@dataclass(frozen=True)
class DrawsOutcome:
    plan: DrawPlan
    total: int
    skipped: int  # stored ok before this call
    failed: tuple[int, ...]  # seeds of draws that failed
    errors: tuple[str, ...]
    wall_s: float


def run_draws(plan: DrawPlan, *, workers: int, backend: str = "local",
              address: str | None = None, progress: bool = True) -> DrawsOutcome:
    """Run the draws not yet stored ok in plan.out (a tqdm bar over draws)."""
    from twin.sweep.executor import check_backend, execute
    from twin.sweep.store import ResultStore
    from twin.sweep.variants import canonical_json

    check_backend(backend)
    t0 = time.perf_counter()
    runs = plan.runs()
    meta = {"draws": canonical_json({"kind": plan.kind, "params": plan.params,
                                     "base_seed": plan.seeds[0]}), "created": str(time.time())}
    with ResultStore.create_or_resume(plan.out, plan.digest, meta) as store:
        done = store.finished_keys()
        todo = [r for r in runs if r.run_key not in done
                or not (plan.run_dir(r.index) / "summary.json").is_file()]
        execute(todo, tasks_of(plan, todo), store, total=len(runs),
                skipped=len(runs) - len(todo), workers=min(workers, max(1, len(todo))),
                backend=backend, address=address, progress=progress)
        stored = {r["run_key"]: r for r in store.runs()}
    bad = [r for r in runs if stored.get(r.run_key, {}).get("status") != "ok"]
    return DrawsOutcome(plan, len(runs), len(runs) - len(todo), tuple(r.seed for r in bad),
                        tuple(str(stored.get(r.run_key, {}).get("error")) for r in bad),
                        time.perf_counter() - t0)
