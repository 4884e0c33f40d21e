"""``twin map``: writes the map file, prints the paper's Table 2 with errors, explains bad input."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import twin.cli.map as cli_map
from twin.cli.main import main
from twin.tools.mapfile import load_map_file
from twin.world import Reflector, SurveyConfig, World, load_world

ROOT = Path(__file__).resolve().parents[1]
PAPER_WORLD = ROOT / "worlds" / "paper_workshop.yaml"
TABLE2 = {"l1": (0.0, 0.0), "l2": (2.676, 0.0), "l3": (6.249, 1.135), "l4": (6.630, 7.979),
          "l5": (6.986, 9.956), "l6": (4.284, 13.954), "l7": (0.378, 12.150),
          "l8": (-0.935, 6.823), "l9": (-1.186, 2.822)}


def _fake_world(xy: dict[str, tuple[float, float]], **survey) -> World:
    """The paper world with other reflectors and survey settings (not re-validated)."""
    base = load_world(PAPER_WORLD)
    refl = tuple(Reflector(i, p, 0.08, 1.2, 1.0, 0 if i in ("l1", "l2") else 1)
                 for i, p in xy.items())
    return replace(base, source="fake_world.yaml", reflectors=refl,
                   survey=SurveyConfig(**survey))


def test_paper_world_writes_map_and_prints_table(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    if not PAPER_WORLD.exists():
        pytest.skip("worlds/paper_workshop.yaml not present")
    out = tmp_path / "map.yaml"
    assert main(["map", "--world", str(PAPER_WORLD), "--seed", "1", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    for rid in TABLE2:
        assert f"\n{rid} " in text
    assert "mean error of the 7 surveyed reflectors: initial" in text
    mf = load_map_file(out)
    truth = np.array(list(TABLE2.values()))
    e0 = np.hypot(*(mf.initial_xy_m - truth).T)[2:].mean()
    e1 = np.hypot(*(mf.optimized_xy_m - truth).T)[2:].mean()
    assert f"initial {e0 * 1e3:.1f} mm, optimized {e1 * 1e3:.1f} mm" in text
    assert e1 < e0


@pytest.mark.parametrize("robust", [False, True])
def test_fake_world_and_robust_flag(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                    capsys: pytest.CaptureFixture[str], robust: bool) -> None:
    monkeypatch.setattr(cli_map, "_load_world", lambda path: _fake_world(TABLE2, sigma_m=0.02))
    out = tmp_path / "m.yaml"
    argv = ["map", "--world", "w.yaml", "--survey-sigma", "0.005", "--out", str(out)]
    assert main(argv + (["--robust"] if robust else [])) == 0
    mf = load_map_file(out)
    assert mf.loss == ("huber" if robust else "linear")
    assert {m.sigma_m for m in mf.measurements} == {0.005}  # --survey-sigma overrides the world
    assert "wrote" in capsys.readouterr().out


def _fails(argv: list[str], capsys: pytest.CaptureFixture[str], *words: str) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("twin map: error: ") and "\n" not in err, err
    for w in words:
        assert w in err, err
    return err


def test_reflector_on_the_gauge_line_is_named(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    xy = {"l1": (0.0, 0.0), "l2": (2.676, 0.0), "l3": (6.0, 0.002), "l4": (3.0, 5.0)}
    pairs = (("l1", "l3"), ("l2", "l3"), ("l1", "l4"), ("l2", "l4"))
    monkeypatch.setattr(cli_map, "_load_world", lambda path: _fake_world(xy, pairs=pairs))
    _fails(["map", "--world", "w.yaml", "--out", str(tmp_path / "m.yaml")], capsys,
           "fake_world.yaml: l3:", "almost on the l1-l2 line")
    assert not (tmp_path / "m.yaml").exists()


def test_unfixed_reflector_is_named(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    pairs = tuple((a, b) for a in TABLE2 for b in TABLE2 if a < b and "l6" not in (a, b))
    pairs += (("l6", "l7"),)
    monkeypatch.setattr(cli_map, "_load_world", lambda path: _fake_world(TABLE2, pairs=pairs))
    _fails(["map", "--world", "w.yaml", "--out", str(tmp_path / "m.yaml")], capsys, "l6:",
           "usable distance")


@pytest.mark.parametrize("extra, words", [(["--survey-sigma", "-1"], ("--survey-sigma",)),
                                          (["--survey-sigma", "nan"], ("> 0",))])
def test_bad_arguments(tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str],
                       words: tuple[str, ...]) -> None:
    _fails(["map", "--world", str(PAPER_WORLD), "--out", str(tmp_path / "m.yaml"), *extra],
           capsys, *words)


def test_missing_world_and_output_directory(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    _fails(["map", "--world", str(tmp_path / "none.yaml"), "--out", str(tmp_path / "m.yaml")],
           capsys, "none.yaml")
    _fails(["map", "--world", str(PAPER_WORLD), "--out", str(tmp_path / "x" / "m.yaml")], capsys,
           "existing directory")


def test_twin_map_is_the_map_compare_builds_under_every_preset(tmp_path: Path) -> None:
    """One map of a world: `twin map --seed S` writes what `twin compare --seed S` surveys,
    with the `paper` preset's survey error growing with distance too (twin map left it out)."""
    import yaml

    from twin.mission.maps import survey_map

    doc = yaml.safe_load(PAPER_WORLD.read_text())
    doc["robot"]["model"] = str(ROOT / "models" / "robot" / "robot.xml")
    doc["imperfections"] = {"preset": "paper"}
    world_file = tmp_path / "world.yaml"
    world_file.write_text(yaml.safe_dump(doc, sort_keys=False))
    world = load_world(world_file)
    assert world.imperfections.site.survey_sigma_rel > 0
    out = tmp_path / "map.yaml"
    assert main(["map", "--world", str(world_file), "--seed", "3", "--out", str(out)]) == 0
    np.testing.assert_array_equal(load_map_file(out).optimized_xy_m,  # one process: same bits
                                  survey_map(world, 3).optimized_xy_m)
