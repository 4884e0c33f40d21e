"""The compare figures say what they draw (issue 31): Fig. 13's ticks are quantiles of the
map's covariance over surveys, Fig. 17's means are over the printed stations only and the
skipped ones are hatched, every legend sits outside the axes, the site view's labels do not
collide and its title names the map whose run colours the units.

Bounds: the quantile radius against closed forms (chi-square with 2 dof, the normal's 99.5 %
point) to 1e-6 relative (a 512-point periodic trapezoid converges exponentially), and against
200 000 seeded draws to 3 standard errors of an empirical quantile (about 0.5 %)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pytest
from conftest import PAPER_WORLD
from matplotlib.figure import Figure
from scipy.stats import chi2, norm

from twin.mission import plots, plots_site
from twin.world import World, load_world


@pytest.fixture(scope="module")
def world() -> World:
    return load_world(PAPER_WORLD)


@pytest.fixture
def captured(monkeypatch: pytest.MonkeyPatch) -> list[Figure]:
    """The figures the plot functions would save (kept open for inspection)."""
    figs: list[Figure] = []

    def keep(fig: Figure, path: Path) -> Path:
        figs.append(fig)
        return path

    monkeypatch.setattr(plots, "_save", keep)
    monkeypatch.setattr(plots_site, "_save", keep)
    yield figs
    for f in figs:
        plt.close(f)


def _rows(world: World, err_mm: dict[str, float], skipped: set[str]) -> list[dict[str, str]]:
    out = []
    for st in world.stations[:5]:
        e = err_mm[st.id] * 1e-3
        out.append({"station": st.id, "est_x": f"{st.xy[0] + e}", "est_y": f"{st.xy[1]}",
                    "true_x": f"{st.xy[0]}", "true_y": f"{st.xy[1]}", "status": "ok",
                    "printed": "0" if st.id in skipped else "1",
                    "print_status": "skipped" if st.id in skipped else "printed",
                    "skip_reason": "estimate degraded: protection level 80.0 mm above the "
                                   "print tolerance 50.0 mm" if st.id in skipped else ""})
    return out


@pytest.fixture
def runs(world: World) -> dict[str, list[dict[str, str]]]:
    ids = [s.id for s in world.stations[:5]]
    # the skipped station is 100 mm off: a mean over all five would be 20.8 / 20.4 mm
    return {"initial": _rows(world, {**dict.fromkeys(ids, 2.0), ids[2]: 100.0}, {ids[2]}),
            "optimized": _rows(world, {**dict.fromkeys(ids, 1.0), ids[2]: 100.0}, {ids[2]})}


def _legend_clear_of_axes(fig: Figure) -> None:
    fig.canvas.draw()
    r = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    assert legends
    for lg in legends:
        box = lg.get_window_extent(r)
        for ax in fig.axes:
            if ax.get_label() == "<colorbar>":
                continue
            assert not box.overlaps(ax.get_window_extent(r)), (lg, ax.get_title())


def test_radius_quantile_matches_closed_forms() -> None:
    s = 0.01
    np.testing.assert_allclose(plots_site.radius_quantile_m(np.eye(2) * s * s, 0.99) / s,
                               np.sqrt(chi2.ppf(0.99, 2)), rtol=1e-6)
    np.testing.assert_allclose(plots_site.radius_quantile_m(np.diag([s * s, 0.0]), 0.99) / s,
                               norm.ppf(0.995), rtol=1e-6)
    assert plots_site.radius_quantile_m(np.zeros((2, 2)), 0.99) == 0.0
    C = np.array([[4.0, 1.5], [1.5, 1.0]]) * 1e-4
    e = np.random.default_rng(7).multivariate_normal([0.0, 0.0], C, 200_000)
    np.testing.assert_allclose(plots_site.radius_quantile_m(C, 0.99),
                               np.quantile(np.hypot(*e.T), 0.99), rtol=0.005)


def test_fig17_means_over_printed_stations_and_skipped_hatched(
        runs: dict[str, list[dict[str, str]]], captured: list[Figure], tmp_path: Path) -> None:
    plots.plot_absolute_errors(runs, tmp_path / "f17.png")
    (fig,) = captured
    total = fig.axes[2]
    assert "initial 2.0 mm (n=4)" in total.get_title()
    assert "optimized 1.0 mm (n=4)" in total.get_title()
    hatched = [p for p in total.patches if p.get_hatch()]
    assert len(hatched) == 2  # the skipped station, once per map
    np.testing.assert_allclose([p.get_height() for p in hatched], 100.0, atol=1e-6)
    text = " ".join(t.get_text() for t in fig.texts)
    assert "protection level 80.0 mm" in text  # the reason is written under the legend
    _legend_clear_of_axes(fig)


def test_fig17_says_none_printed_instead_of_a_nan_mean(world: World, captured: list[Figure],
                                                        tmp_path: Path) -> None:
    ids = [s.id for s in world.stations[:5]]
    runs = {"initial": _rows(world, dict.fromkeys(ids, 2.0), set(ids)),
            "optimized": _rows(world, dict.fromkeys(ids, 1.0), {ids[0]})}
    plots.plot_absolute_errors(runs, tmp_path / "f17.png")
    (fig,) = captured
    for ax in fig.axes[:3]:
        assert "nan" not in ax.get_title()
        assert "initial - (none printed)" in ax.get_title()
    assert "optimized 1.0 mm (n=4)" in fig.axes[2].get_title()


@pytest.mark.parametrize("fn", [plots.plot_station_coordinates, plots.plot_relative_errors])
def test_station_figures_draw_markers_in_mm_not_lines(
        fn: Any, runs: dict[str, list[dict[str, str]]], captured: list[Figure],
        tmp_path: Path) -> None:
    fn(runs, tmp_path / "f.png")
    (fig,) = captured
    data = [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_marker() == "o"]
    assert len(data) >= 4  # two maps, printed and not printed stations
    for line in data:  # markers only: no line joins two stations
        assert line.get_linestyle() in ("None", "none", ""), line
    ys = np.concatenate([ln.get_ydata() for ln in data])
    assert np.nanmax(np.abs(ys)) > 50  # the 100 mm station error in mm, not 0.1 m
    _legend_clear_of_axes(fig)


def test_site_view_legend_outside_labels_apart_title_names_the_map(
        world: World, runs: dict[str, list[dict[str, str]]], captured: list[Figure],
        tmp_path: Path) -> None:
    plots_site.plot_site(tmp_path, world, runs, tmp_path / "site.png")
    (fig,) = captured
    (ax,) = fig.axes
    assert "optimized map" in ax.get_title()
    _legend_clear_of_axes(fig)
    fig.canvas.draw()
    r = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    labels = [t for t in ax.texts if t.get_text() in {s.id for s in world.stations}
              | {x.id for x in world.reflectors}]
    assert len(labels) == len(world.stations) + len(world.reflectors)
    boxes = [t.get_window_extent(r) for t in labels]
    overlaps = [(labels[i].get_text(), labels[j].get_text()) for i in range(len(boxes))
                for j in range(i + 1, len(boxes)) if boxes[i].overlaps(boxes[j])]
    assert not overlaps


def test_fig13_says_what_the_ticks_are(world: World, captured: list[Figure],
                                       tmp_path: Path) -> None:
    from twin.mission.maps import survey_map
    from twin.tools.mapfile import write_map

    write_map(tmp_path / "map.yaml", survey_map(world, 1),
              {r.id: r.diameter_m for r in world.reflectors})
    plots_site.plot_map_errors(tmp_path, world, tmp_path / "f13.png")
    (fig,) = captured
    labels = [t.get_text() for lg in fig.legends for t in lg.get_texts()]
    assert any("99 % of surveys within" in s for s in labels)
    assert "over surveys" in fig.get_suptitle()
    _legend_clear_of_axes(fig)


def test_asbuilt_figure_draws_the_joints_it_promises(monkeypatch: pytest.MonkeyPatch,
                                                     tmp_path: Path) -> None:
    from twin.mission import asbuilt_report
    from twin.mission.asbuilt import AsBuiltReport, JointAsBuilt

    figs: list[Figure] = []
    monkeypatch.setattr(plt, "close", figs.append)  # keep the figure the function closes
    design = (("A", (np.array([[2.0, 2.0], [2.0, 3.0]]),)),
              ("B", (np.array([[2.0, 3.0], [2.0, 4.0]]),)))
    asbuilt_report.plot_asbuilt(AsBuiltReport((), (), (), design), tmp_path / "a.png", "x map")
    joint = JointAsBuilt("A", "end", "SA", "B", "start", "SB", 20, -0.013, 0.0, 0.013)
    asbuilt_report.plot_asbuilt(AsBuiltReport((), (joint,), (), design), tmp_path / "b.png")
    none, one = figs
    assert "x map" in none.get_suptitle() and "no joints" in none.get_suptitle()
    assert "blue ring: joint" in one.get_suptitle()
    rings = [ln for ln in one.axes[0].get_lines() if ln.get_marker() == "o"]
    assert len(rings) == 1 and tuple(rings[0].get_xydata()[0]) == (2.0, 3.0)
    assert any(t.get_text() == "-13.0" for t in one.axes[0].texts)
    monkeypatch.undo()
    for f in figs:
        plt.close(f)
