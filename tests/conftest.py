"""Shared fixtures: the paper world, its Simulation, the paper's tables."""

from __future__ import annotations

import csv
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]


def pytest_configure(config: pytest.Config) -> None:
    """The suite runs as the CLI does: one BLAS thread (twin.tools.threads)."""
    from twin.tools.threads import limit_blas_threads

    limit_blas_threads()

PAPER_WORLD = ROOT / "worlds" / "paper_workshop.yaml"
PAPER_DIR_CANDIDATES = [ROOT.parent / "shared" / "paper", ROOT / "tests" / "data"]


def mutated_paper_world(tmp_path: Path, mutate: Callable[[dict[str, Any]], None]) -> Path:
    """The paper world's YAML changed by ``mutate`` (its robot model by absolute path), written
    to ``tmp_path / "world.yaml"``."""
    data = yaml.safe_load(PAPER_WORLD.read_text())
    data["robot"]["model"] = str(ROOT / "models" / "robot" / "robot.xml")
    mutate(data)
    p = tmp_path / "world.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def paper_table(name: str) -> list[dict[str, str]]:
    """Rows of one of the paper's CSV tables (shared/paper, or the copy under tests/data)."""
    for d in PAPER_DIR_CANDIDATES:
        p = d / name
        if p.is_file():
            with p.open() as f:
                return list(csv.DictReader(f))
    raise FileNotFoundError(name)


@pytest.fixture(scope="session")
def paper_world():
    from twin.world import load_world

    return load_world(PAPER_WORLD)


@pytest.fixture(scope="session")
def paper_sim(paper_world):
    from twin.sim.simulation import Simulation

    sim = Simulation(paper_world)
    yield sim
    sim.close()


def print_anyway(cfg):  # type: ignore[no-untyped-def]
    """``cfg`` (a MissionConfig) with both protection-level gates (the station's DIN 18202
    tolerance and the localizer's 50 mm) opened to 0.1 m: for tests of printing, walls, turns
    and seams that need a wall standing, not of the gate (tests/test_station_policy.py and
    tests/test_mission.py test the gate). Issue 27's fault modes put the protection level of
    a station with 4-5 reflectors in view at 15-80 mm, above its 12-20 mm tolerance."""
    import dataclasses

    from twin.mission.config import with_overrides

    return with_overrides(dataclasses.replace(cfg, print_tolerance_m=0.1),
                          {"estimator.localizer.integrity.print_tolerance_m": 0.1})


def reduced_paper_site(seed: int) -> tuple[Any, Any]:
    """The paper world with 720-beam scans at 10 Hz and its optimized map from survey ``seed``:
    the bag tests' site (small bags, the same map everywhere)."""
    import dataclasses

    from twin.mission.maps import landmark_maps, survey_map
    from twin.world import load_world

    world = load_world(PAPER_WORLD)
    world = dataclasses.replace(world, scanner=dataclasses.replace(world.scanner, samples=720,
                                                                   rate_hz=10))
    return world, landmark_maps(world, survey_map(world, seed))["optimized"]


@pytest.fixture(scope="session")
def fzk(tmp_path_factory):  # type: ignore[no-untyped-def]
    """The FZK-Haus ground floor imported (shared/data/ifc) as a world, once a session."""
    pytest.importorskip("ifcopenshell")
    from twin.building.ifc import read_ifc
    from twin.building.plan import plan_site
    from twin.building.worldfile import write_world
    from twin.tools.shared import shared_data_dir

    data = shared_data_dir()
    path = None if data is None else data / "ifc" / "AC20-FZK-Haus.ifc"
    if path is None or not path.is_file():
        pytest.skip("shared/data not found")
    return write_world(plan_site(read_ifc(path)), tmp_path_factory.mktemp("fzk") / "house.yaml")
