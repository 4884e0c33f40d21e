"""The video's status overlay and the top view's scale (issue 31): what MissionStatus says at
each phase of a station, that the panel is drawn into the frame's top-left corner and nowhere
else, and that the orthographic top view carries a scale bar of the right length.

Bounds: the panel changes more than 20 % of its corner's pixels (white text on a darkened box)
and none outside its box; m/px of the top camera is its fovy over the image height exactly."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PAPER_WORLD

from twin.core.scan import Scan
from twin.mission.video_status import MissionStatus
from twin.sim.overlay import draw_scale_and_axes, draw_text_panel, nice_length_m


def _status() -> MissionStatus:
    return MissionStatus(("S1", "S2"), 0.4)


def test_status_follows_the_station_phases() -> None:
    s = _status()
    s.on_truth(0.0, np.array([1.0, 2.0, 0.0]))
    s.on_estimate(0.0, np.array([1.003, 2.004, 0.0]), np.diag([4e-6, 4e-6, 1e-6]), "ok")
    s.on_odometry(0.0, (0.3, 0.0), 0.0, 0.02)
    assert s.phase() == "driving" and s.station == "S1"
    s.on_odometry(1.0, (0.0, 0.0), 0.0, 0.02)
    assert s.phase() == "settling / measuring"
    s.on_fix(2.0, 0.0123)
    s.on_event(2.0, "S1", "arrived", "offset 3.0 mm after 1 approaches")
    s.on_event(2.0, "S1", "reset", "prior ok")
    assert s.phase() == "printing"
    lines = s.lines(3.0)
    assert "station S1 (1/2)" in lines[0] and "printing" in lines[0]
    assert "position error 5.0 mm" in lines[1] and "1-sigma 2.0 mm" in lines[1]
    assert lines[2] == "protection level of the last fix 12.3 mm"
    s.on_truth(3.5, np.array([1.3, 2.0, 0.0]))  # moved on since: the estimate's own instant
    assert "position error 5.0 mm" in s.lines(3.5)[1]
    s.on_event(4.0, "S1", "printed", "placement 1.0 mm")
    s.on_event(9.0, "S2", "skipped", "estimate degraded: only 2 reflectors")
    lines = s.lines(10.0)
    assert "all 2 stations served" in lines[0] and "done" in lines[0]
    assert lines[-1] == "S2 skipped: estimate degraded: only 2 reflectors"
    assert len(s.lines(100.0)) == 2  # the outcome is shown for HOLD_S only
    s.on_estimate(101.0, np.array([9.0, 9.0, 0.0]), np.eye(3), "lost")
    assert "position error -" in s.lines(101.0)[1]


def test_scan_rays_end_on_the_reflector_returns() -> None:
    s = _status()
    angles = np.array([0.0, np.pi / 2, np.pi])
    scan = Scan("front", 0.0, angles, np.array([2.0, 3.0, np.nan]), np.full(3, 3000.0),
                np.array([True, False, True]), np.zeros(3, bool), np.array([1.0, 1.0, 0.0]))
    s.on_scans(0.0, [scan])
    (ray,) = s.rays()  # the flagged beam with a range; not the unflagged, not the NaN
    np.testing.assert_allclose(ray, [[1.0, 1.0, 0.4], [3.0, 1.0, 0.4]], atol=1e-12)


def test_panel_is_drawn_in_its_corner_only() -> None:
    img = np.full((180, 320, 3), 120, np.uint8)
    out = draw_text_panel(img, ["t = 12.0 s   station S1 (1/2)   printing", "error 5.0 mm"])
    changed = np.abs(out.astype(int) - img).sum(axis=2) > 30
    assert changed[:40, :160].mean() > 0.2
    assert not changed[60:, :].any() and not changed[:, 300:].any()


def test_scale_bar_length() -> None:
    assert nice_length_m(7.3) == 5.0 and nice_length_m(0.25) == 0.2 and nice_length_m(1.0) == 1.0
    img = np.full((360, 640, 3), 60, np.uint8)
    out = draw_scale_and_axes(img, 0.02)  # 640 px = 12.8 m: a 2 m bar of 100 px
    dark = out.sum(axis=2) < 30
    widths = [np.ptp(np.flatnonzero(row)) + 1 for row in dark[:, :300] if row.sum() >= 40]
    assert max(widths) == 100  # the bar's outline row: 2 m at 0.02 m/px
    counts = [int(row.sum()) for row in dark[:, :300] if row.sum() >= 40]
    assert 52 in counts  # inside: the black half (1 m = 50 px) and the white half's two edges


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_top_view_and_video_frames_carry_the_overlays(tmp_path) -> None:
    from twin.mission.video import VideoRecorder
    from twin.sim.render import RenderConfig, SceneRenderer
    from twin.sim.simulation import Simulation
    from twin.world import load_world

    world = load_world(PAPER_WORLD)
    with Simulation(world, threads=False) as sim:
        with SceneRenderer(sim.view_model, RenderConfig(320, 240, "top")) as r:
            cam = sim.view_model.camera("site_top").id
            assert r.m_per_px() == pytest.approx(sim.view_model.cam_fovy[cam] / 240, rel=1e-12)
        with SceneRenderer(sim.view_model, RenderConfig(320, 240, "perspective")) as r:
            assert r.m_per_px() is None
            plain = r.render(sim.view()).astype(int)
        status = _status()
        with VideoRecorder(sim.view_model, tmp_path / "v.mp4", 25, 320, 240, "perspective",
                           status=status) as rec:
            framed = rec.image(sim, 12.0).astype(int)
            rec.frame(sim, 12.0)
        assert "v.mp4" in rec.summary() and rec.n_frames == 1
    changed = np.abs(framed - plain).sum(axis=2) > 30
    assert changed[:30, :150].mean() > 0.1  # the status panel
    assert changed[150:, :].mean() < 0.01  # and the scene below it untouched
