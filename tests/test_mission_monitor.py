"""The reflector monitor in the mission (issue 16): robot-side expected visibility, a removed
reflector named missing, a moved one named with what the robot did; lost stations not plotted."""

from __future__ import annotations

import numpy as np
from conftest import mutated_paper_world

from twin.core.consistency import MonitorConfig
from twin.core.landmarks import LandmarkMap
from twin.core.localizer import PoseEstimate
from twin.mission import MissionConfig
from twin.mission.drive import site_obstacles
from twin.mission.loop import run_mission
from twin.mission.maps import landmark_maps, survey_map
from twin.mission.plots import _est
from twin.robot.monitor import MissionMonitor, blocked, body_blocked, sight_units
from twin.robot.occupancy import Obstacle
from twin.world import load_world

IDS = ("a", "b", "c", "d")
XY = np.array([[3.0, 0.0], [0.0, 3.0], [-3.0, 0.0], [0.0, -3.0]])


def _est_at(used: tuple[str, ...], excluded: tuple[str, ...] = ()) -> PoseEstimate:
    return PoseEstimate(0.0, 0.0, 0.0, np.eye(3) * 1e-6, "ok", used, 0.001, 8,
                        excluded=excluded, reflector_nis=tuple((u, 1.0) for u in used))


def test_a_wall_blocks_the_sight_line_and_a_far_obstacle_does_not() -> None:
    a, b = np.array([[0.0, 0.0]]), np.array([[3.0, 0.0]])
    wall = np.array([[1.5, 0.0]])
    assert blocked(a, b, wall, np.array([0.06]))[0]
    assert not blocked(a, b, np.array([[1.5, 0.5]]), np.array([0.06]))[0]
    assert not blocked(a, b, b.copy(), np.array([0.04]))[0]  # the target's own pole


def test_a_removed_reflector_is_named_missing_after_three_stations_not_before() -> None:
    mon = MissionMonitor(LandmarkMap(IDS, XY, np.full(4, 0.08)), [(0.0, 0.0, 0.0)], 0.2)
    for k in range(3):
        named = mon.observe(_est_at(("a", "b", "c")), [], None)
        assert any("d missing" in n for n in named) == (k == 2), (k, named)
    # behind a wall the robot printed: not expected, never missing
    mon = MissionMonitor(LandmarkMap(IDS, XY, np.full(4, 0.08)), [(0.0, 0.0, 0.0)], 0.2)
    wall = [Obstacle(np.array([[0.0, -1.5]]), 0.06)]
    for _ in range(4):
        named = mon.observe(_est_at(("a", "b", "c")), wall, None)
    assert not any("missing" in n for n in named)


def test_a_moved_reflector_is_named_with_what_the_robot_did() -> None:
    mon = MissionMonitor(LandmarkMap(IDS, XY, np.full(4, 0.08)), [(0.0, 0.0, 0.0)], 0.2)
    for _ in range(3):
        named = mon.observe(_est_at(("a", "b", "c"), excluded=("d",)),
                            [], np.array([[0.6, -3.0]]))
    assert "reflector d moved (innovations above the gate): excluded from the fix" in named
    assert any(n.startswith("unmapped reflective target at (0.60, -3.00)") for n in named)


def test_a_lost_station_has_no_estimate_in_the_plots() -> None:
    rows = [{"est_x": "1.0", "status": "ok"}, {"est_x": "2.0", "status": "lost"}]
    v = _est(rows, "x")
    assert v[0] == 1.0 and np.isnan(v[1])


def test_a_silent_scanner_expects_nothing() -> None:
    """A dead scanner's sight lines do not make reflectors 'missing' (only the live one's)."""
    lmap = LandmarkMap(IDS, XY, np.full(4, 0.08))
    # scanner "front" sees d, scanner "rear" has a wall towards d
    mon = MissionMonitor(lmap, [(0.0, 0.0, 0.0), (0.0, 0.0, 0.0)], 0.2, ["front", "rear"])
    est = _est_at(("a", "b", "c"))
    assert "d" in mon.expected_visible(est, [])
    assert mon.expected_visible(est, [], silent=("front", "rear")) == []


# a 2.4 x 1.4 m platform at the origin (yaw 0), one scanner on its front-left corner facing out
BODY_M = (2.4, 1.4)
CORNER = [(1.2, 0.7, 0.785)]
AROUND = LandmarkMap(("out", "behind", "top", "side"),
                     np.array([[6.0, 4.0], [-6.0, -4.0], [0.0, 8.0], [8.0, -6.0]]),
                     np.full(4, 0.08))


def test_a_reflector_behind_the_robot_body_is_not_expected() -> None:
    """The corner scanner sees 270 degrees: the line to 'behind' crosses the platform."""
    est = _est_at(("out", "top", "side"))
    mon = MissionMonitor(AROUND, CORNER, 0.2, footprint_m=BODY_M)
    assert mon.expected_visible(est, []) == ["out", "top", "side"]
    for _ in range(5):  # never seen, never missing
        named = mon.observe(est, [], None)
    assert not any("missing" in n for n in named), named
    # the same robot without a body would call it missing
    assert "behind" in MissionMonitor(AROUND, CORNER, 0.2).expected_visible(est, [])


def test_the_body_blocks_lines_into_it_not_lines_leaving_past_its_edge() -> None:
    s, half = np.array([1.2, 0.7]), (1.2, 0.7)
    ang = np.radians([-30.0, 0.0, 10.0, 45.0, 100.0])  # from the top edge (pointing -x), outward +
    t = s + 10.0 * np.stack([-np.cos(ang), np.sin(ang)], axis=1)
    # into the body (-30), along the edge (0: within the margin) blocked; 10, 45, 100 free
    assert body_blocked(s, t, half).tolist() == [True, True, False, False, False]
    # a scanner in the middle of a side sees nothing through the platform
    assert body_blocked(np.array([0.0, -0.7]), np.array([[0.0, 5.0], [0.0, -5.0]]),
                        half).tolist() == [True, False]


def test_a_one_layer_wall_hides_no_reflector_and_a_removed_one_is_named(paper_world) -> None:
    """A reduced print (one 5 cm layer) stands below the 0.40 m scan plane: the walls printed
    before S5 must not hide l2 (taken away) from the robot at S5, which then names it; the
    same walls printed whole do hide it."""
    w = paper_world
    st = w.station("S5")
    used = ("l1", "l3", "l4", "l5", "l6", "l7", "l8", "l9")  # all but l2
    est = PoseEstimate(st.xy[0], st.xy[1], st.yaw_rad, np.eye(3) * 1e-6, "ok",
                       used, 0.001, 20, reflector_nis=tuple((u, 1.0) for u in used))
    lmap = LandmarkMap(tuple(r.id for r in w.reflectors),
                       np.array([r.xy for r in w.reflectors]), np.full(len(w.reflectors), 0.08))
    mounts = [(1.2, 0.7, 0.785), (-1.2, -0.7, -2.356)]
    names = list(w.robot.scanners)
    printed = ["U1", "U2", "U3", "U4"]
    L = w.walls.layer_height_m

    def walls(height_m: float) -> list[Obstacle]:
        tall = sight_units(w, printed, lambda _u: height_m, names)
        return site_obstacles(w, tall, 0.1, False)

    mon = MissionMonitor(lmap, mounts, 0.2, names, w.robot.footprint_m)
    assert "l2" not in mon.expected_visible(est, walls(w.walls.height_m))  # U4 hides it
    for _ in range(MonitorConfig().missing_after):
        named = mon.observe(est, walls(L), None)
    assert named == ("reflector l2 missing (not seen where it must be visible)",), named


def test_a_mission_names_the_removed_reflector_and_no_other(tmp_path) -> None:
    """A reduced mission (one layer, fast print, small scans): the front-left scanner dies at
    S2 and l2 is taken away at S3. Only the rear-right scanner sees, its view partly hidden by
    the platform, past one-layer walls that hide nothing (U4 between S5 and l2): l2 is named
    missing by S5 (three stations without it), no reflector that is in place is."""
    def faults(doc: dict) -> None:
        doc["scanner"].update({"samples": 1800, "rate_hz": 10})
        doc["faults"] = [
            {"kind": "scanner_dead", "scanner": "scanner_front_left", "at": {"station": "S2"}},
            {"kind": "reflector_removed", "reflector": "l2", "at": {"station": "S3"}}]

    world = load_world(mutated_paper_world(tmp_path, faults))
    lm = landmark_maps(world, survey_map(world, 3))["optimized"]
    cfg = MissionConfig(fast_print=True, layers=1, station_order=("S1", "S2", "S3", "S4", "S5"))
    res = run_mission(world, lm, cfg, 3, progress=False)
    missing = {n.split()[1] for s in res.stations for n in s.monitor if "missing" in n}
    assert missing == {"l2"}, [s.monitor for s in res.stations]


# -- the cause with evidence (issue 32, item 2) ------------------------------------------------

def _fix(used: tuple[str, ...], nis: float = 1.0, **kw: object) -> PoseEstimate:
    return PoseEstimate(0.0, 0.0, 0.0, np.eye(3) * 1e-6, "ok", used, 0.001, 8,
                        reflector_nis=tuple((u, nis if u == "d" else 1.0) for u in used),
                        **kw)  # type: ignore[arg-type]


def test_a_dead_scanner_explains_the_reflector_only_it_saw() -> None:
    """d was seen while both scanners returned data; once "rear" is silent d is not seen:
    the dead scanner explains it (the live one's prediction is no evidence it was removed)."""
    mon = MissionMonitor(LandmarkMap(IDS, XY, np.full(4, 0.08)),
                         [(0.0, 0.0, 0.0), (0.0, 0.0, 0.0)], 0.2, ["front", "rear"])
    mon.observe(_fix(("a", "b", "c", "d")), [], None)
    for _ in range(4):
        named = mon.observe(_fix(("a", "b", "c")), [], None, silent=("rear",))
    assert not any("missing" in n for n in named), named
    assert any(n.startswith("reflector d unseen since scanner rear went silent")
               for n in named), named
    # seen again (the scanner is back): the explanation goes, nothing is named
    assert mon.observe(_fix(("a", "b", "c", "d")), [], None) == ()
    # a reflector last seen with only "front" live is missing when not seen: no excuse
    mon.observe(_fix(("a", "b", "c", "d")), [], None, silent=("rear",))
    for _ in range(3):
        named = mon.observe(_fix(("a", "b", "c")), [], None, silent=("rear",))
    assert "reflector d missing (not seen where it must be visible)" in named, named


def test_a_decoy_beside_a_reflector_is_named_decoy_not_moved() -> None:
    """A second target beside d doubles it at one fix; at the next ones the two merge into one
    detection off d (high NIS): the cause with evidence is the decoy, not a moved d."""
    mon = MissionMonitor(LandmarkMap(IDS, XY, np.full(4, 0.08)), [(0.0, 0.0, 0.0)], 0.2)
    mon.observe(_fix(("a", "b", "c"), decoys=("d",), excluded=("d",)), [], None)
    for _ in range(3):
        named = mon.observe(_fix(("a", "b", "c", "d"), nis=50.0), [], None)
    assert not any("moved" in n for n in named), named
    assert any(n.startswith("reflector d: decoy beside it") for n in named), named
    # without the decoy, the same innovations name d moved
    mon = MissionMonitor(LandmarkMap(IDS, XY, np.full(4, 0.08)), [(0.0, 0.0, 0.0)], 0.2)
    for _ in range(3):
        named = mon.observe(_fix(("a", "b", "c", "d"), nis=50.0), [], None)
    assert any(n.startswith("reflector d moved (innovations") for n in named), named


def test_a_reflector_moved_beyond_the_gate_is_moved_not_missing() -> None:
    """d moved 0.3 m: its detection is too far to be associated, so d is not seen at its place
    and an unmapped target keeps appearing 0.3 m from it: moved, with the distance."""
    mon = MissionMonitor(LandmarkMap(IDS, XY, np.full(4, 0.08)), [(0.0, 0.0, 0.0)], 0.2)
    for _ in range(3):
        named = mon.observe(_fix(("a", "b", "c")), [], np.array([[0.3, -3.0]]))
    assert not any("missing" in n or "unmapped" in n for n in named), named
    assert any(n.startswith("reflector d moved 0.30 m") for n in named), named
    # a target 3 m away from any reflector is a new target, and d (not seen) is missing
    mon = MissionMonitor(LandmarkMap(IDS, XY, np.full(4, 0.08)), [(0.0, 0.0, 0.0)], 0.2)
    for _ in range(3):
        named = mon.observe(_fix(("a", "b", "c")), [], np.array([[1.5, 1.5]]))
    assert "reflector d missing (not seen where it must be visible)" in named, named
    assert any(n.startswith("unmapped reflective target at (1.50, 1.50)") for n in named)
