"""Static evaluation of a layout: no driving, no printing, just "what does the robot see at
station s when the walls of phase k stand".

Phase k = the units of the first k stations (in station order) fully printed, k = 0..n-1. With
``phases="arrival"`` station k+1 is evaluated at phase k (what stands when the robot arrives
there); with ``phases="all"`` every station at every phase. For each (station, phase) the robot is
placed at the station's true pose, both scanners scan, and the localizer solves globally (no
prior) against the map. Reported per row:

* ``n_visible`` / ``visible_ids``: true reflectors hit by at least ``MIN_HITS`` flagged beams of
  one scanner (flagged returns, off the robot itself, within the reflector's radius + 2 cm of its
  true centre), the union over both scanners;
* ``n_matched`` / ``matched_ids``: reflectors the estimate used; ``n_wrong``: used but not
  visible (a wrong association);
* position / heading error of the estimate against the truth pose, status, the estimate's GDOP;
* ``gdop_visible`` and ``crlb_pos_sigma_m``: the geometry of the visible set at the true pose
  (:mod:`twin.core.crlb`), with the nominal per-beam noise: range sigma = the scanner's
  ``range_sigma_m``, bearing sigma = beam spacing / sqrt(12); one observation per scanner and
  visible reflector. ``crlb_pos_sigma_m = sqrt(C_xx + C_yy)``.

One :class:`~twin.sim.simulation.Simulation` serves the whole run: walls are toggled, nothing
is rebuilt. Every scan draws from its own Generator, spawned from the run's SeedSequence with
the key ``(SCAN_STREAM, phase, station index)``, so a row does not depend on evaluation order.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from twin.core.crlb import crlb, gdop
from twin.core.geometry import wrap_angle
from twin.core.landmarks import LandmarkMap
from twin.core.localizer import Localizer, LocalizerConfig, PoseEstimate
from twin.core.scan import Scan, ScannerExtrinsics
from twin.sim.simulation import Simulation
from twin.world import World
from twin.world.localization import localizer_config

MIN_HITS = 2
HIT_MARGIN_M = 0.02
SCAN_STREAM = 2


@dataclass(frozen=True)
class StationPhaseRow:
    """One station at one build phase (also the row format of mission results)."""

    station: str
    station_index: int  # position in the station order (0-based)
    phase: int  # number of units printed (those of the first `phase` stations)
    n_visible: int | None
    visible_ids: str | None  # comma-separated
    n_matched: int | None
    matched_ids: str | None
    n_wrong: int | None
    n_detections: int | None
    pos_error_m: float | None  # None when there is no estimate (lost / ambiguous)
    heading_error_rad: float | None
    status: str
    gdop_used: float | None
    gdop_visible: float | None
    crlb_pos_sigma_m: float | None
    residual_m: float | None
    printed: bool | None = None  # mission mode
    skip_reason: str | None = None  # mission mode

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


ROW_FIELDS = tuple(StationPhaseRow.__dataclass_fields__)


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def visible_per_scanner(scans: Sequence[Scan], world: World) -> dict[str, list[int]]:
    """Indices of true reflectors hit by >= MIN_HITS flagged beams, per scanner."""
    xy = np.array([r.xy for r in world.reflectors], dtype=float)
    radius = np.array([0.5 * r.diameter_m for r in world.reflectors]) + HIT_MARGIN_M
    out: dict[str, list[int]] = {}
    for s in scans:
        ok = s.flag & ~s.self_hit & np.isfinite(s.ranges_m)
        x, y, yaw = (float(v) for v in s.pose_world)
        a = s.angles_rad[ok] + yaw
        r = s.ranges_m[ok]
        pts = np.stack([x + r * np.cos(a), y + r * np.sin(a)], axis=1)
        if len(pts) == 0:
            out[s.scanner] = []
            continue
        d = np.linalg.norm(pts[:, None, :] - xy[None, :, :], axis=2)
        hits = (d <= radius[None, :]).sum(axis=0)
        out[s.scanner] = [int(i) for i in np.flatnonzero(hits >= MIN_HITS)]
    return out


def visible_geometry(T_world_base: np.ndarray, world: World,
                     extrinsics: Sequence[ScannerExtrinsics],
                     visible: dict[str, list[int]]) -> tuple[float | None, float | None]:
    """(GDOP, CRLB position sigma) of the visible set at the true pose."""
    ext = {e.name: np.asarray(e.T_base_scanner, float) for e in extrinsics}
    rows = [(ext[name], i) for name, idx in sorted(visible.items()) for i in idx]
    if not rows:
        return None, None
    T_bs = np.array([r[0] for r in rows], dtype=float)
    xy = np.array([world.reflectors[r[1]].xy for r in rows], dtype=float)
    sigma_b = (2.0 * math.pi / world.scanner.samples) / math.sqrt(12.0)
    sigma_r = max(world.scanner.range_sigma_m, 1e-6)
    C = crlb(T_world_base, T_bs, xy, sigma_r, sigma_b)
    pos = float(C[0, 0] + C[1, 1])
    return _finite(gdop(T_world_base, T_bs, xy)), _finite(math.sqrt(pos)) if pos >= 0 else None


def phase_plan(n_stations: int, phases: str) -> list[tuple[int, list[int]]]:
    """[(phase k, station indices evaluated at k)]."""
    if phases == "arrival":
        return [(k, [k]) for k in range(n_stations)]
    return [(k, list(range(n_stations))) for k in range(n_stations)]


def evaluate_static(sim: Simulation, world: World, landmarks: LandmarkMap,
                    seed_seq: np.random.SeedSequence, phases: str = "arrival",
                    config: LocalizerConfig | None = None,
                    estimates: list[tuple[np.ndarray, PoseEstimate]] | None = None
                    ) -> list[StationPhaseRow]:
    """Rows for every (station, phase) of the plan; ``world.stations`` gives the order.
    ``estimates`` (optional) receives (true pose, estimate) of every row, e.g. for NEES."""
    cfg = config or localizer_config(world, landmarks)
    sim.reset()
    sim.walls.set_all(0)
    extrinsics = sim.extrinsics()
    loc = Localizer(landmarks, extrinsics, cfg)
    ids = [r.id for r in world.reflectors]
    rows: list[StationPhaseRow] = []
    printed = 0
    for k, stations in phase_plan(len(world.stations), phases):
        while printed < k:  # walls grow monotonically: print the next station's unit
            sim.walls.set_layers(world.stations[printed].unit, None)
            printed += 1
        for si in stations:
            st = world.stations[si]
            T = np.array([st.xy[0], st.xy[1], st.yaw_rad])
            sim.set_base_pose((st.xy[0], st.xy[1], st.yaw_rad))
            rng = np.random.default_rng(np.random.SeedSequence(
                seed_seq.entropy, spawn_key=(*seed_seq.spawn_key, SCAN_STREAM, k, si)))
            scans = sim.scan(rng)
            vis = visible_per_scanner(scans, world)
            vis_ids = sorted({ids[i] for v in vis.values() for i in v},
                             key=ids.index)
            g_vis, sig = visible_geometry(T, world, extrinsics, vis)
            est = loc.localize(scans)
            if estimates is not None:
                estimates.append((T, est))
            have = est.status not in ("lost", "ambiguous") and math.isfinite(est.x)
            pos_err = math.hypot(est.x - T[0], est.y - T[1]) if have else None
            head_err = abs(float(wrap_angle(est.yaw - T[2]))) if have else None
            used = list(est.used)
            rows.append(StationPhaseRow(
                station=st.id, station_index=si, phase=k, n_visible=len(vis_ids),
                visible_ids=",".join(vis_ids), n_matched=len(used), matched_ids=",".join(used),
                n_wrong=len(set(used) - set(vis_ids)), n_detections=est.n_detections,
                pos_error_m=pos_err, heading_error_rad=head_err, status=str(est.status),
                gdop_used=_finite(est.gdop), gdop_visible=g_vis, crlb_pos_sigma_m=sig,
                residual_m=_finite(est.residual_m)))
    return rows
