"""``twin regress`` on hand-written --runs summaries: pairing by seed, verdicts, exit codes,
refusals (issue 25 item 3). The end-to-end check on real draws is tests/test_runs.py."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from twin.cli.main import main
from twin.core.spread import spread

SEEDS = [4, 5, 6, 7]
BASE_MM = [10.0, 30.0, 14.0, 22.0]  # a survey's luck dominates the spread between draws


def _summary(d: Path, mean_mm: list[float], n_printed: list[int],
             seeds: list[int] | None = None) -> Path:
    seeds = SEEDS if seeds is None else seeds
    figs = {"mean_error_m": spread([v * 1e-3 for v in mean_mm]).as_dict(),
            "max_error_m": spread([2e-3 * v for v in mean_mm]).as_dict(),
            "n_printed": spread([float(n) for n in n_printed]).as_dict()}
    doc: dict[str, Any] = {"runs": len(seeds), "kind": "run", "seeds": seeds, "failed": [],
                           "maps": ["optimized"], "optimized": figs}
    d.mkdir(parents=True, exist_ok=True)
    (d / "summary.json").write_text(json.dumps(doc))
    return d


def _regress(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(["regress", *args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_same_draws_are_no_change(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a = _summary(tmp_path / "a", BASE_MM, [15, 15, 14, 15])
    code, out, _ = _regress(capsys, str(a), str(a))
    assert code == 0
    assert out.count("no change") == 3 and "worse" not in out.split("verdict:")[0]


def test_a_shift_smaller_than_the_spread_is_found_by_pairing(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a = _summary(tmp_path / "a", BASE_MM, [15, 15, 14, 15])
    worse_mm = [v + d for v, d in zip(BASE_MM, [2.0, 2.5, 1.8, 2.2], strict=True)]
    b = _summary(tmp_path / "b", worse_mm, [15, 15, 14, 15])
    code, out, _ = _regress(capsys, str(a), str(b), "--metric", "mean_error_m")
    assert code == 1 and "worse" in out
    code, _, _ = _regress(capsys, str(b), str(a), "--metric", "mean_error_m")
    assert code == 0  # the other way round it is better
    code, _, _ = _regress(capsys, str(a), str(b), "--metric", "mean_error_m",
                          "--threshold", "3")  # 3 mm matter, 2 mm do not
    assert code == 0
    code, out, _ = _regress(capsys, str(a), str(b), "--json")
    doc = json.loads(out)
    verdicts = {(c["map"], c["metric"]): c["verdict"] for c in doc["comparisons"]}
    assert code == 1 and verdicts[("optimized", "mean_error_m")] == "worse"
    assert verdicts[("optimized", "max_error_m")] == "worse"
    assert verdicts[("optimized", "n_printed")] == "no change"


def test_fewer_printed_stations_are_worse(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    a = _summary(tmp_path / "a", BASE_MM, [15, 15, 14, 15])
    b = _summary(tmp_path / "b", BASE_MM, [13, 14, 12, 13])
    code, out, _ = _regress(capsys, str(a), str(b), "--metric", "n_printed")
    assert code == 1 and "worse" in out
    code, _, _ = _regress(capsys, str(a), str(b), "--threshold", "n_printed=3",
                          "--metric", "n_printed")
    assert code == 0


def test_draws_pair_by_seed_not_by_position(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    a = _summary(tmp_path / "a", BASE_MM, [15] * 4)
    b = _summary(tmp_path / "b", BASE_MM[::-1], [15] * 4, seeds=SEEDS[::-1])
    code, out, _ = _regress(capsys, str(a), str(b), "--json")
    assert code == 0
    c = json.loads(out)["comparisons"][0]
    assert c["diff_ci95"] == [0.0, 0.0] and c["verdict"] == "no change"


@pytest.mark.parametrize("case, expect", [
    ("other seeds", "seeds"), ("missing", "summary.json"), ("not json", "JSON"),
    ("one run", "runs"), ("short values", "values"), ("bad metric", "--metric"),
    ("bad threshold", "--threshold")])
def test_refusals_are_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                          case: str, expect: str) -> None:
    a = _summary(tmp_path / "a", BASE_MM, [15] * 4)
    b = tmp_path / "b"
    extra: list[str] = []
    if case == "other seeds":
        _summary(b, BASE_MM, [15] * 4, seeds=[0, 1, 2, 3])
    elif case == "not json":
        b.mkdir()
        (b / "summary.json").write_text("{runs: ")
    elif case == "one run":  # a plain compare's summary.json has no "runs"
        b.mkdir()
        (b / "summary.json").write_text(json.dumps({"world": "w", "seed": 0}))
    elif case == "short values":
        _summary(b, BASE_MM, [15] * 4)
        doc = json.loads((b / "summary.json").read_text())
        doc["optimized"]["mean_error_m"]["values"] = [0.01]
        (b / "summary.json").write_text(json.dumps(doc))
    elif case == "bad metric":
        _summary(b, BASE_MM, [15] * 4)
        extra = ["--metric", "rms"]
    elif case == "bad threshold":
        _summary(b, BASE_MM, [15] * 4)
        extra = ["--threshold", "-1"]
    code, out, err = _regress(capsys, str(a), str(b), *extra)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and expect in err and "Traceback" not in err
