"""Apply a world's ``faults:`` schedule (:mod:`twin.world.faults`) to a running Simulation.

The mission calls :meth:`FaultSchedule.apply` once per tick with the simulated time and the
station it serves; every fault whose trigger is due starts (and a lasting one ends when its
``until`` is due), once, through the model only:

* reflector moved: its geoms (the scanned cylinder, its cap) placed at the new xy, in the
  simulation model and in the scan model;
* reflector removed: its geoms hidden (alpha 0: rays skip them; no collision);
* reflector added / spurious targets: the hidden cylinders the builder prepared shown;
* reflector installed (a world reflector's ``installed_at``): its geoms, compiled hidden, shown
  (without their material: the view shows it plain, rays and scans as any reflector);
* scanner dead: that scanner returns nothing; degraded: extra range noise and dropouts;
* kidnap: the base teleported by the fault's offset (in the base frame);
* arm slowed: the arm's drives reach only ``speed_scale`` of their datasheet joint speeds (the
  plant slews the servo set-points at that rate, ``Simulation.arm_speed_scale``);
* joint limit: one axis's range (its joint stop and its servo's control range, which the
  print IK reads) shrunk to ``range_deg`` (within the nominal range); restored at ``until``.

Each start and end is returned as a :class:`FaultEvent` for the station report and summary.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from twin.core.geometry import compose
from twin.sim.builder import OBSTACLE_CONAFFINITY, OBSTACLE_CONTYPE, fault_geom_name
from twin.sim.scanner import ScannerSim
from twin.sim.simulation import Simulation
from twin.world.faults import Fault


@dataclass(frozen=True)
class FaultEvent:
    t_s: float
    station: str | None
    index: int  # position in the world's faults list
    kind: str
    phase: str  # "start" | "end"
    description: str


@dataclass
class FaultSchedule:
    """The faults of ``sim.world`` and which of them have started / ended."""

    faults: tuple[Fault, ...]
    started: set[int] = field(default_factory=set)
    ended: set[int] = field(default_factory=set)
    stations_seen: list[str] = field(default_factory=list)
    events: list[FaultEvent] = field(default_factory=list)

    @classmethod
    def of(cls, sim: Simulation) -> FaultSchedule:
        return cls(sim.world.faults)

    def apply(self, sim: Simulation, t_s: float, station: str | None) -> list[FaultEvent]:
        """Start and end every fault due at ``t_s`` with the mission at ``station``; the
        events of this call (also appended to :attr:`events`)."""
        if station is not None and station not in self.stations_seen:
            self.stations_seen.append(station)
        new: list[FaultEvent] = []
        for f in self.faults:
            if f.index not in self.started and f.at.due(t_s, station, self.stations_seen):
                _start(sim, f)
                self.started.add(f.index)
                new.append(FaultEvent(t_s, station, f.index, f.kind, "start", f.describe()))
            if (f.index in self.started and f.index not in self.ended and f.until is not None
                    and f.until.due(t_s, station, self.stations_seen)):
                _end(sim, f)
                self.ended.add(f.index)
                new.append(FaultEvent(t_s, station, f.index, f.kind, "end", f.describe()))
        self.events += new
        return new

    def active(self) -> tuple[Fault, ...]:
        """Faults started and not ended (for the station report)."""
        return tuple(f for f in self.faults if f.index in self.started
                     and f.index not in self.ended)


def _models(sim: Simulation) -> list[tuple[mujoco.MjModel, mujoco.MjData]]:
    return sim.bound_models()


def _geom_ids(model: mujoco.MjModel, names: list[str]) -> list[int]:
    out = []
    for nm in names:
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, nm)
        if gid >= 0:
            out.append(gid)
    return out


def _reflector_geoms(model: mujoco.MjModel, rid: str) -> list[int]:
    return _geom_ids(model, [f"reflector_{rid}", f"reflector_{rid}_cap"])


def _show(model: mujoco.MjModel, gids: list[int], on: bool) -> None:
    """Show or hide geoms for rays and contacts. MuJoCo's rays skip a geom whose alpha is 0,
    its material's alpha when it has one: a hidden geom loses its material (for good)."""
    for g in gids:
        if not on:
            model.geom_matid[g] = -1
        model.geom_rgba[g, 3] = 1.0 if on else 0.0
        model.geom_contype[g] = OBSTACLE_CONTYPE if on else 0
        model.geom_conaffinity[g] = OBSTACLE_CONAFFINITY if on else 0


def _scanner(sim: Simulation, name: str | None) -> ScannerSim:
    return next(s for s in sim.scanners if s.name == name)


def _start(sim: Simulation, f: Fault) -> None:
    if f.kind == "reflector_moved":
        x, y = f.xy[0]
        for model, _ in _models(sim):
            for g in _reflector_geoms(model, str(f.reflector)):
                model.geom_pos[g, :2] = (x, y)
    elif f.kind == "reflector_removed":
        for model, _ in _models(sim):
            _show(model, _reflector_geoms(model, str(f.reflector)), False)
    elif f.kind == "reflector_installed":
        for model, _ in _models(sim):
            _show(model, _geom_ids(model, [f"reflector_{f.reflector}"]), True)
            for g in _geom_ids(model, [f"reflector_{f.reflector}_cap"]):  # decor: no contacts
                model.geom_rgba[g, 3] = 1.0
    elif f.kind in ("reflector_added", "spurious_targets"):
        for model, _ in _models(sim):
            _show(model, _geom_ids(model, [fault_geom_name(f.index, k)
                                           for k in range(len(f.xy))]), True)
    elif f.kind == "scanner_dead":
        _scanner(sim, f.scanner).blind = True
    elif f.kind == "scanner_degraded":
        s = _scanner(sim, f.scanner)
        s.extra_sigma_m, s.dropout = f.range_sigma_m, f.dropout
    elif f.kind == "kidnap":
        sim.set_base_pose(compose(sim.base_pose(), np.asarray(f.delta_base, float)).tolist())
    elif f.kind == "arm_slowed":
        sim.arm_speed_scale = f.speed_scale
    elif f.kind == "joint_limit":
        _joint_range(sim, str(f.joint), f.range_rad)
    _refresh(sim)


def _joint_range(sim: Simulation, axis: str, range_rad: tuple[float, float] | None) -> None:
    """Axis ``axis`` limited to ``range_rad`` inside its nominal range (None: nominal)."""
    m = sim.model
    jid, aid = m.joint(f"{axis}_joint").id, m.actuator(f"{axis}_joint").id
    lo0, hi0 = sim.nominal_jnt_range[jid]
    if range_rad is None:
        lo, hi = lo0, hi0
    else:
        lo, hi = max(lo0, range_rad[0]), min(hi0, range_rad[1])
        if lo > hi:  # disjoint from the nominal range: the joint is locked at the nearer end
            lo = hi = lo0 if range_rad[1] < lo0 else hi0
    m.jnt_range[jid] = (lo, hi)
    m.actuator_ctrlrange[aid] = (lo, hi)


def _end(sim: Simulation, f: Fault) -> None:
    if f.kind == "scanner_dead":
        _scanner(sim, f.scanner).blind = not sim.world.scanner_enabled(str(f.scanner))
    elif f.kind == "scanner_degraded":
        s = _scanner(sim, f.scanner)
        s.extra_sigma_m, s.dropout = 0.0, 0.0
    elif f.kind == "spurious_targets":
        for model, _ in _models(sim):
            _show(model, _geom_ids(model, [fault_geom_name(f.index, k)
                                           for k in range(len(f.xy))]), False)
    elif f.kind == "arm_slowed":
        sim.arm_speed_scale = 1.0
    elif f.kind == "joint_limit":
        _joint_range(sim, str(f.joint), None)
    _refresh(sim)


def _refresh(sim: Simulation) -> None:
    """Kinematics after moving geoms (world geoms' xpos); scans sync their own data."""
    mujoco.mj_kinematics(sim.model, sim.data)
    sim.sync_scan_model()
