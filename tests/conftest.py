"""Shared fixtures: the paper world, its Simulation, the paper's tables."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAPER_WORLD = ROOT / "worlds" / "paper_workshop.yaml"
PAPER_DIR_CANDIDATES = [ROOT.parent / "shared" / "paper", ROOT / "tests" / "data"]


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
