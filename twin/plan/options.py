"""How ``twin plan-layout`` runs (executor, verification, progress): one frozen value."""

from __future__ import annotations

from dataclasses import dataclass

VERIFY_MODES = ("missions", "static", "none")


@dataclass(frozen=True)
class RunOptions:
    backend: str = "local"
    workers: int = 1
    address: str | None = None
    verify: bool = True  # False: no verification at all (``--verify none``)
    order: bool = False
    progress: bool = False
    verify_seeds: int = 1  # seeds 0..n-1 of the verification (spread over surveys)
    # "missions": reduced missions of the planned and the base world's layout per survey
    # seed (twin/plan/verify_missions.py); "static": the static sweep (verify_static.py)
    verify_mode: str = "static"
    samples: int | None = None  # beams per scan of the missions (None: the world's)
    scan_rate_hz: float = 10.0  # scan rate while driving of the verification missions
    strict: bool = False
