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
