"""Map files: round trip, validation (unknown keys, bad values) and atomic writes."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import yaml

from twin.core.distance_graph import DistanceGraph
from twin.core.landmarks import LandmarkMap
from twin.core.mapping import MapResult, SolverConfig, build_map
from twin.core.survey import simulate_survey
from twin.errors import InputError
from twin.tools.mapfile import load_map, load_map_file, refined_map_file, write_map

IDS = ("l1", "l2", "l3", "l4", "l5", "l6", "l7", "l8", "l9")
XY = np.array([[0.0, 0.0], [2.676, 0.0], [6.249, 1.135], [6.630, 7.979], [6.986, 9.956],
               [4.284, 13.954], [0.378, 12.150], [-0.935, 6.823], [-1.186, 2.822]])
LEFT = {i: 1 for i in IDS[2:]}


def _result(seed: int = 0, robust: bool = False) -> MapResult:
    blunders = [("l4", "l7", 0.5)] if robust else []
    s = simulate_survey(IDS, XY, np.random.default_rng(seed), blunders=blunders)
    return build_map(s, LEFT, SolverConfig(loss="huber") if robust else None)


@pytest.fixture()
def written(tmp_path: Path) -> tuple[Path, MapResult]:
    res = _result()
    p = tmp_path / "map.yaml"
    write_map(p, res, {i: (0.1 if i == "l5" else 0.08) for i in IDS})
    return p, res


@pytest.mark.parametrize("robust", [False, True])
def test_round_trip(tmp_path: Path, robust: bool) -> None:
    res = _result(2, robust)
    p = tmp_path / "m.yaml"
    write_map(p, res, 0.08)
    mf = load_map_file(p)
    assert mf.ids == IDS and mf.gauge == ("l1", "l2")
    np.testing.assert_array_equal(mf.initial_xy_m, res.initial_xy_m)  # full precision
    np.testing.assert_array_equal(mf.optimized_xy_m, res.optimized_xy_m)
    np.testing.assert_array_equal(mf.cov_xy, res.cov_xy)
    assert (mf.iterations, mf.rms_m, mf.method, mf.loss) == (res.iterations, res.rms_m,
                                                             res.method, res.loss)
    assert len(mf.measurements) + len(mf.blunders) == len(res.measurements)
    assert {(m.a, m.b) for m in mf.blunders} == ({("l4", "l7")} if robust else set())
    assert [p.name for p in tmp_path.iterdir()] == ["m.yaml"]  # no temporary left behind


def test_file_measurements_reproduce_the_optimum(written: tuple[Path, MapResult]) -> None:
    """The optimum is a stationary point of the cost built from the file alone."""
    p, res = written
    mf = load_map_file(p)
    g = DistanceGraph(mf.survey())
    x = g.pack(mf.optimized_xy_m)
    grad = g.jacobian(x).T @ g.residuals(x)
    assert np.max(np.abs(grad)) < 1e-6  # whitened units; |residual| ~ 1
    again = build_map(mf.survey(), LEFT)
    np.testing.assert_allclose(again.optimized_xy_m, mf.optimized_xy_m, atol=1e-6)


@pytest.mark.parametrize("source", ["initial", "optimized"])
def test_load_map_gives_a_landmark_map(written: tuple[Path, MapResult], source: str) -> None:
    p, res = written
    lm = load_map(p, source)
    assert isinstance(lm, LandmarkMap) and lm.ids == IDS
    want = res.initial_xy_m if source == "initial" else res.optimized_xy_m
    np.testing.assert_array_equal(lm.xy_m, want)
    assert lm.diameter_m[lm.index("l5")] == 0.1 and lm.diameter_m[0] == 0.08
    assert (lm.cov_xy is None) == (source == "initial")


def _edit(p: Path, change) -> None:
    doc = yaml.safe_load(p.read_text())
    change(doc)
    p.write_text(yaml.safe_dump(doc))


@pytest.mark.parametrize("change, key", [
    (lambda d: d.update(extra=1), "extra"),
    (lambda d: d["solver"].update(lambda_=1), "solver.lambda_"),
    (lambda d: d["reflectors"][3].update(colour="red"), "reflectors[3].colour"),
    (lambda d: d["measurements"][0].update(weight=2), "measurements[0].weight"),
])
def test_unknown_keys_are_rejected(written: tuple[Path, MapResult], change, key: str) -> None:
    p, _ = written
    _edit(p, change)
    with pytest.raises(InputError) as info:
        load_map_file(p)
    assert info.value.source == str(p) and info.value.key == key
    assert "known key" in info.value.expected


@pytest.mark.parametrize("change, key, words", [
    (lambda d: d.pop("gauge"), "gauge", "required"),
    (lambda d: d.update(gauge=["l1", "l99"]), "gauge", "known reflector"),
    (lambda d: d["reflectors"][2].update(cov=[[1.0, 0.5], [0.4, 1.0]]), "reflectors[2].cov",
     "symmetric"),
    (lambda d: d["reflectors"][2].update(cov=[[1.0, 2.0], [2.0, 1.0]]), "reflectors[2].cov",
     "positive"),
    (lambda d: d["reflectors"][2].update(optimized=[1.0]), "reflectors[2].optimized", "2 numbers"),
    (lambda d: d["reflectors"][4].update(id="l3"), "reflectors[4].id", "unique"),
    (lambda d: d["measurements"][1].update(b="l42"), "measurements[1].b", "known reflector"),
    (lambda d: d["measurements"][1].update(sigma_m=0), "measurements[1].sigma_m", "> 0"),
    (lambda d: d["solver"].update(method="newton"), "solver.method", "one of"),
])
def test_bad_values_are_explained(written: tuple[Path, MapResult], change, key: str,
                                  words: str) -> None:
    p, _ = written
    _edit(p, change)
    with pytest.raises(InputError) as info:
        load_map_file(p)
    assert info.value.key == key and words in info.value.expected, str(info.value)


def test_bad_source_and_missing_file(tmp_path: Path, written: tuple[Path, MapResult]) -> None:
    with pytest.raises(InputError, match="initial"):
        load_map(written[0], "truth")
    with pytest.raises(InputError, match="readable file"):
        load_map_file(tmp_path / "nope.yaml")


def test_write_is_atomic(tmp_path: Path, written: tuple[Path, MapResult],
                         monkeypatch: pytest.MonkeyPatch) -> None:
    p, res = written
    before = p.read_text()

    def boom(src: str, dst: str) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        write_map(p, _result(5), 0.08)
    assert p.read_text() == before  # old file intact
    assert sorted(x.name for x in tmp_path.iterdir()) == ["map.yaml"]  # temp removed
    with pytest.raises(InputError, match="writable"):
        write_map(tmp_path / "no" / "dir.yaml", res, 0.08)


def _refined(res: MapResult) -> LandmarkMap:
    """A refined map as the SLAM back end hands it out: the survey's rows moved a little, a
    learned reflector appended, a joint covariance with cross terms (gauge rows zero)."""
    rng = np.random.default_rng(4)
    k = len(res.ids) + 1
    A = rng.normal(0.0, 1e-3, (2 * k, 2 * k))
    joint = A @ A.T
    for g in (0, 1):  # the gauge: l1, l2
        joint[2 * g:2 * g + 2, :] = 0.0
        joint[:, 2 * g:2 * g + 2] = 0.0
    xy = np.vstack([res.optimized_xy_m + rng.normal(0.0, 0.003, res.optimized_xy_m.shape),
                    [[8.8, 5.0]]])
    xy[:2] = res.optimized_xy_m[:2]
    cov = np.stack([joint[2 * i:2 * i + 2, 2 * i:2 * i + 2] for i in range(k)])
    return LandmarkMap((*res.ids, "new1"), xy, np.full(k, 0.08), cov, joint)


def test_a_refined_map_round_trips_with_its_learned_reflector_and_joint_cov(
        tmp_path: Path) -> None:
    res = _result()
    ref = _refined(res)
    p = tmp_path / "map_final.yaml"
    write_map(p, refined_map_file(res, ref, {"new1": "S12"}, 321), 0.08)
    mf = load_map_file(p)
    assert mf.learned == {"new1": "S12"} and mf.refine_updates == 321
    np.testing.assert_array_equal(mf.optimized_xy_m, ref.xy_m)  # written with repr: exact
    lm = load_map(p)
    assert lm.ids == ref.ids and lm.cov_joint is not None
    np.testing.assert_array_equal(lm.cov_joint, ref.cov_joint)  # stored, not re-derived
    # the learned reflector is not part of the survey: the survey is the original one
    sv = mf.survey()
    assert "new1" not in sv.ids and sv.measurements == res.measurements
    # and a file written from the loaded one is the same file
    q = tmp_path / "again.yaml"
    write_map(q, mf, 0.08)
    assert q.read_text() == p.read_text()


def test_a_plain_map_has_no_refined_section(written: tuple[Path, MapResult]) -> None:
    p, _ = written
    doc = yaml.safe_load(p.read_text())
    assert "refined" not in doc and all("learned" not in r for r in doc["reflectors"])
    mf = load_map_file(p)
    assert mf.learned == {} and mf.cov_joint is None


@pytest.mark.parametrize("change, expected", [
    (lambda d: d["refined"].update(cov_joint=[[0.0]]), "list of rows"),
    (lambda d: d["refined"]["cov_joint"][3].__setitem__(0, 1.0), "positive semi-definite"),
    (lambda d: d["reflectors"][9].update(learned="yes"), "true or false"),
])
def test_bad_refined_sections_are_explained(tmp_path: Path, change, expected: str  # type: ignore[no-untyped-def]
                                            ) -> None:
    res = _result()
    p = tmp_path / "map_final.yaml"
    write_map(p, refined_map_file(res, _refined(res), {"new1": "S12"}, 5), 0.08)
    doc = yaml.safe_load(p.read_text())
    change(doc)
    p.write_text(yaml.safe_dump(doc))
    with pytest.raises(InputError, match=expected):
        load_map_file(p)
