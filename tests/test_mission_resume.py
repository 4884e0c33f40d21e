"""No crash loses a run (issue 16, item 3): a mission that fails writes what it has and ends in
one line; resumed from the checkpoint of its last finished station it gives the same report as
a run never stopped (the reduced setting of tests/test_determinism.py)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from conftest import PAPER_WORLD
from test_determinism import _outputs

import twin.mission.loop as loop_mod
from twin.cli.main import main
from twin.mission.checkpoint import CHECKPOINT_NAME

REDUCED = ["--world", str(PAPER_WORLD), "--seed", "2", "--fast", "--samples", "720",
           "--scan-rate", "10", "--layers", "1", "--stations", "S1,S2,S3", "--no-progress"]


def _fail_at(monkeypatch: pytest.MonkeyPatch, station: str, exc: BaseException) -> None:
    """The test hook: ``run_station`` raises ``exc`` when it reaches ``station``."""
    real = loop_mod.run_station

    def run_station(loop, driver, printer, policy, st, *a):  # type: ignore[no-untyped-def]
        if st.id == station:
            loop.tick(10.0)  # the simulation has moved on since the checkpoint
            raise exc
        return real(loop, driver, printer, policy, st, *a)
    monkeypatch.setattr(loop_mod, "run_station", run_station)


@pytest.fixture(scope="module")
def map_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("map") / "m.yaml"
    assert main(["map", "--world", str(PAPER_WORLD), "--seed", "2", "--out", str(p)]) == 0
    return p


def test_failed_mission_writes_what_it_has_and_resumes_to_the_same_bytes(
        map_file: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    whole = tmp_path / "whole"
    assert main(["run", *REDUCED, "--map", str(map_file), "--out", str(whole)]) == 0
    assert not (whole / CHECKPOINT_NAME).exists()  # a finished run keeps no checkpoint
    capsys.readouterr()

    cut = tmp_path / "cut"
    with monkeypatch.context() as m:
        _fail_at(m, "S3", ZeroDivisionError("injected by the test"))
        assert main(["run", *REDUCED, "--map", str(map_file), "--out", str(cut)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert "S3" in err and "ZeroDivisionError: injected by the test" in err
    doc = json.loads((cut / "summary.json").read_text())
    assert doc["status"] == "failed" and "injected by the test" in doc["reason"]
    with open(cut / "stations.csv") as fh:
        assert [r["station"] for r in csv.DictReader(fh)] == ["S1", "S2"]
    # the trajectory so far: the whole run's up to where the cut one stopped (the failure ticked
    # the simulation on from the S2 checkpoint, so its last rows may differ)
    cut_rows = (cut / "traj_est.tum").read_text().splitlines()
    whole_rows = (whole / "traj_est.tum").read_text().splitlines()
    assert 10 < len(cut_rows) < len(whole_rows)
    assert cut_rows[:-5] == whole_rows[:len(cut_rows) - 5]
    assert "ZeroDivisionError" in (cut / "error.log").read_text()
    assert (cut / CHECKPOINT_NAME).is_file()

    assert main(["run", "--resume", str(cut), "--no-progress"]) == 0
    assert not (cut / CHECKPOINT_NAME).exists() and not (cut / "error.log").exists()
    a, b = _outputs(whole), _outputs(cut)
    assert a.keys() == b.keys()
    for name, data in a.items():
        assert b[name] == data, name


def test_interrupt_is_one_line_and_exit_130(map_file: Path, tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    _fail_at(monkeypatch, "S1", KeyboardInterrupt())
    assert main(["run", *REDUCED, "--map", str(map_file), "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "interrupted" in err
    doc = json.loads((out / "summary.json").read_text())
    assert doc["status"] == "failed" and doc["n_stations"] == 0
    # the checkpoint of the initial fix: resumable from S1
    assert (out / CHECKPOINT_NAME).is_file()


def test_resume_rejects_a_directory_without_checkpoint(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    assert main(["run", "--resume", str(tmp_path)]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    (tmp_path / CHECKPOINT_NAME).write_bytes(b"garbage")
    assert main(["run", "--resume", str(tmp_path)]) == 2
    assert main(["run", "--resume", str(tmp_path), "--seed", "3", "--fast"]) == 2


def test_a_refining_run_resumes_to_the_same_refined_map(
        map_file: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``--refine-map``: the refiner's state is in the checkpoint, and the resumed run writes
    the refined map a run never stopped writes (same process: same bits)."""
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    assert main(["run", *REDUCED, "--refine-map", "--map", str(map_file),
                 "--out", str(whole)]) == 0
    with monkeypatch.context() as m:
        _fail_at(m, "S3", ZeroDivisionError("injected by the test"))
        assert main(["run", *REDUCED, "--refine-map", "--map", str(map_file),
                     "--out", str(cut)]) == 1
    assert not (cut / "map_final.yaml").exists()
    assert main(["run", "--resume", str(cut), "--no-progress"]) == 0
    assert (cut / "map_final.yaml").read_text() == (whole / "map_final.yaml").read_text()
    a = json.loads((whole / "summary.json").read_text())
    b = json.loads((cut / "summary.json").read_text())
    assert b["map_error_after_m"] == a["map_error_after_m"] and "learned_reflectors" in b
