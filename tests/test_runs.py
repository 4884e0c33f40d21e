"""``--runs N`` end to end at a tiny scale (issue 25 items 2-4): draws that differ, intervals
that contain their means, draw i = the plain command with seed S+i, a rerun that resumes, and
``twin regress``: a run against itself is no change (exit 0), against the same seeds with a
survey four times as noisy is worse (exit 1). Two stations, one layer, 720 beams at 10 Hz."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path
from typing import Any

import pytest
from conftest import PAPER_WORLD

from twin.cli.main import main
from twin.world import load_world

TINY = ["--world", str(PAPER_WORLD), "--fast", "--samples", "720", "--scan-rate", "10",
        "--layers", "1", "--stations", "S1,S2", "--no-progress"]
SEED = 3


def _compare(out: Path, *extra: str) -> int:
    return main(["compare", *TINY, "--seed", str(SEED), "--out", str(out), *extra])


@pytest.fixture(scope="module")
def base(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("runs") / "base"
    assert _compare(out, "--runs", "3", "--workers", "2", "--no-plots") == 0
    return out


def _summary(d: Path) -> dict[str, Any]:
    return json.loads((d / "summary.json").read_text())


def test_summary_holds_every_draw_with_its_spread(base: Path) -> None:
    doc = _summary(base)
    assert doc["runs"] == 3 and doc["seeds"] == [SEED, SEED + 1, SEED + 2]
    assert doc["failed"] == []
    for name in ("initial", "optimized"):
        for k in ("mean_error_m", "max_error_m", "n_printed"):
            f = doc[name][k]
            assert len(f["values"]) == 3 and None not in f["values"]
            assert f["mean"] == pytest.approx(sum(f["values"]) / 3, rel=1e-12)
            lo, hi = f["ci95"]
            assert lo <= f["mean"] <= hi
    red = doc["reduction_pct"]
    assert len(red["values"]) == 3 and red["ci95"][0] <= red["mean"] <= red["ci95"][1]
    # three surveys: three different maps, hence different station errors
    maps = {(base / f"run_{i}" / "map.yaml").read_text() for i in range(3)}
    assert len(maps) == 3
    assert len(set(doc["initial"]["mean_error_m"]["values"])) == 3



def test_distribution_plots(base: Path) -> None:
    from twin.experiment.draws import DrawPlan
    from twin.experiment.plots import errors_over_draws, make_draw_plots
    from twin.experiment.summary import summarize_draws

    plan = DrawPlan("compare", base, (SEED, SEED + 1, SEED + 2), {}, {})
    errs = errors_over_draws(plan, ["initial", "optimized"])
    for m in ("initial", "optimized"):  # one error per draw and measured station
        assert set(errs[m]) <= {"S1", "S2"} and all(len(v) <= 3 for v in errs[m].values())
        assert sum(len(v) for v in errs[m].values()) >= 3
    paths = make_draw_plots(plan, summarize_draws(plan, ()))
    assert [p.name for p in paths] == ["fig17_station_errors_box.png", "mean_error_draws.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_draw_i_is_the_plain_compare_with_seed_s_plus_i(base: Path, tmp_path: Path) -> None:
    # one host, another process: the same bits (tests/test_determinism.py)
    one = tmp_path / "one"
    assert main(["compare", *TINY, "--seed", str(SEED + 1), "--no-plots", "--out",
                 str(one)]) == 0
    for f in ("map.yaml", "summary.json", "initial/stations.csv", "optimized/stations.csv"):
        assert (one / f).read_bytes() == (base / "run_1" / f).read_bytes(), f


def test_rerun_resumes_and_other_options_are_refused(base: Path,
                                                     capsys: pytest.CaptureFixture[str]
                                                     ) -> None:
    before = _summary(base)
    assert _compare(base, "--runs", "3") == 0  # plots on: not a figure, same draws
    assert "3 draws (3 already done)" in capsys.readouterr().out
    assert _summary(base) == before
    # a kill before the last draw was committed: the rerun does that draw only, same figures
    con = sqlite3.connect(str(base / "results.sqlite"))
    with con:
        con.execute("DELETE FROM runs WHERE seed = ?", (SEED + 2,))
    con.close()
    assert _compare(base, "--runs", "3", "--no-plots") == 0
    assert "3 draws (2 already done)" in capsys.readouterr().out
    assert _summary(base) == before
    assert _compare(base, "--runs", "3", "--survey-sigma", "0.02") == 2  # another experiment
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "another spec" in err
    assert _compare(base, "--runs", "2", "--video") == 2


def test_regress_against_itself_and_a_noisier_survey(base: Path, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]
                                                     ) -> None:
    assert main(["regress", str(base), str(base)]) == 0
    assert "nothing worse" in capsys.readouterr().out
    sigma = load_world(PAPER_WORLD).survey.sigma_m
    noisy = tmp_path / "noisy"
    assert _compare(noisy, "--runs", "3", "--workers", "2", "--no-plots",
                    "--survey-sigma", str(4 * sigma)) == 0
    capsys.readouterr()
    assert main(["regress", str(base), str(noisy), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    worse = {(c["map"], c["metric"]) for c in doc["comparisons"] if c["verdict"] == "worse"}
    # four times the survey's sigma is about four times the maps' reflector errors in every
    # draw (the survey's noise is all of a map's error): the paired ratio's interval is far
    # from 1 even over three draws. S1 and S2 stand 4 m from the gauge reflectors l1/l2, where
    # the joint map covariance keeps the optimized map's station errors at the scanner's level:
    # there the station errors need not move (all fifteen stations: README, issue 25's check)
    assert {("initial", "map_error_m"), ("optimized", "map_error_m")} <= worse, worse
    ratios = {c["map"]: c["ratio"] for c in doc["comparisons"] if c["metric"] == "map_error_m"}
    assert all(2.0 < r < 8.0 for r in ratios.values()), ratios  # ~4, with three draws' spread
