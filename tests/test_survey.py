"""Survey simulation and the initial map (paper Eqs. 2-3), including the explained errors."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from twin.core.initial_map import initial_map, unfixable
from twin.core.survey import MapError, Measurement, Survey, simulate_survey
from twin.errors import InputError

# Table 2 of the paper, optimized columns: the ground truth of the paper world.
IDS = ("l1", "l2", "l3", "l4", "l5", "l6", "l7", "l8", "l9")
XY = np.array([[0.0, 0.0], [2.676, 0.0], [6.249, 1.135], [6.630, 7.979], [6.986, 9.956],
               [4.284, 13.954], [0.378, 12.150], [-0.935, 6.823], [-1.186, 2.822]])
LEFT = {i: 1 for i in IDS[2:]}


def _exact(pairs: list[tuple[str, str]] | None = None, ids=IDS, xy=XY, **kw) -> Survey:
    """A survey with negligible noise (1e-12 m)."""
    return simulate_survey(ids, xy, np.random.default_rng(0), sigma_m=1e-12, pairs=pairs, **kw)


def test_core_modules_do_not_import_mujoco_or_yaml() -> None:
    code = ("import sys, twin.core.survey, twin.core.mapping; "
            "print(any(m.split('.')[0] in ('mujoco', 'yaml') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_noise_statistics_and_determinism(seed: int) -> None:
    rng_xy = np.random.default_rng(100 + seed)
    xy = rng_xy.uniform(0, 40, size=(60, 2))
    ids = [f"r{i}" for i in range(60)]
    a = simulate_survey(ids, xy, np.random.default_rng(seed), gauge=("r0", "r1"), sigma_m=0.01,
                        sigma_rel=0.001)
    b = simulate_survey(ids, xy, np.random.default_rng(seed), gauge=("r0", "r1"), sigma_m=0.01,
                        sigma_rel=0.001)
    assert a == b
    assert len(a.measurements) == 60 * 59 // 2 - 1  # all pairs but the gauge pair
    index = {n: i for i, n in enumerate(ids)}
    true_d = np.array([np.hypot(*(xy[index[m.a]] - xy[index[m.b]])) for m in a.measurements])
    sig = np.array([m.sigma_m for m in a.measurements])
    np.testing.assert_allclose(sig, 0.01 + 0.001 * true_d, rtol=1e-12)
    z = (np.array([m.distance_m for m in a.measurements]) - true_d) / sig
    assert abs(z.mean()) < 0.1 and abs(z.std() - 1.0) < 0.05  # 1769 samples: 4 sigma bounds


def test_pair_selection_range_explicit_and_blunders() -> None:
    near = simulate_survey(IDS, XY, np.random.default_rng(0), max_range_m=5.0)
    index = {n: i for i, n in enumerate(IDS)}
    assert near.measurements and all(
        np.hypot(*(XY[index[m.a]] - XY[index[m.b]])) <= 5.0 for m in near.measurements)
    pairs = [("l1", "l3"), ("l2", "l3"), ("l1", "l2")]
    s = simulate_survey(IDS, XY, np.random.default_rng(0), pairs=pairs,
                        blunders=[("l3", "l1", 0.5)], sigma_m=1e-9)
    assert [(m.a, m.b) for m in s.measurements] == pairs[:2]  # gauge pair not measured
    np.testing.assert_allclose(s.measurements[0].distance_m, np.hypot(*XY[2]) + 0.5, atol=1e-6)
    assert s.gauge == ("l1", "l2") and s.gauge_xy == ((0.0, 0.0), (2.676, 0.0))


def test_noise_free_initial_map_is_exact() -> None:
    init = initial_map(_exact(), LEFT)
    np.testing.assert_allclose(init.xy_m, XY, atol=1e-9)
    assert init.anchors[2] == ("l1", "l2") and init.anchors[0] is None


def test_side_hint_mirrors_about_the_gauge_line() -> None:
    init = initial_map(_exact(), {**LEFT, "l5": -1})
    np.testing.assert_allclose(init.xy_m[4], [XY[4, 0], -XY[4, 1]], atol=1e-9)


def test_placement_without_gauge_distances_generalizes() -> None:
    """l9 has no distance to l1/l2: placed from l3, l7, l8 (no hint needed, 3 distances)."""
    pairs = [(a, b) for i, a in enumerate(IDS) for b in IDS[i + 1:]
             if not ("l9" in (a, b) and ({a, b} & {"l1", "l2"}))]
    init = initial_map(_exact(pairs), {k: v for k, v in LEFT.items() if k != "l9"})
    np.testing.assert_allclose(init.xy_m, XY, atol=1e-6)
    assert "l9" not in init.anchors[8]  # type: ignore[operator]


def _raises(survey: Survey, sides, reflector: str, words: str) -> MapError:
    with pytest.raises(MapError) as info:
        initial_map(survey, sides)
    msg = str(info.value)
    assert isinstance(info.value, InputError)
    assert info.value.key.endswith(reflector) or info.value.key == reflector, msg
    assert words in msg, msg
    return info.value


def test_error_fewer_than_two_distances() -> None:
    pairs = [("l1", "l3"), ("l1", "l4"), ("l2", "l4")]
    _raises(_exact(pairs, ids=IDS[:4], xy=XY[:4]), LEFT, "l3", "usable distance")


def test_error_graph_does_not_fix_a_reflector() -> None:
    """l3, l4, l5 only measured among themselves: each has 2 distances, none to a placed one."""
    pairs = [("l3", "l4"), ("l4", "l5"), ("l3", "l5")]
    _raises(_exact(pairs, ids=IDS[:5], xy=XY[:5]), LEFT, "l3", "does not fix it")
    s = _exact(pairs, ids=IDS[:5], xy=XY[:5])
    assert unfixable(s, s.measurements) == ["l3", "l4", "l5"]


@pytest.mark.parametrize("y_m", [0.0, 0.003, -0.02])
def test_error_reflector_almost_on_the_gauge_line(y_m: float) -> None:
    xy = np.array([[0.0, 0.0], [2.676, 0.0], [6.0, y_m]])
    s = simulate_survey(("l1", "l2", "lx"), xy, np.random.default_rng(0), sigma_m=0.01)
    _raises(s, {"lx": 1}, "lx", "almost on the l1-l2 line")


def test_error_triangle_inequality_with_the_gauge() -> None:
    s = simulate_survey(IDS, XY, np.random.default_rng(0), blunders=[("l1", "l4", 5.0)])
    _raises(s, LEFT, "l4", "triangle inequality")


def test_error_triangle_inequality_among_measured_distances() -> None:
    pairs = [("l1", "l3"), ("l2", "l3"), ("l1", "l4"), ("l2", "l4"), ("l3", "l9"), ("l4", "l9"),
             ("l3", "l4")]
    s = _exact(pairs, ids=IDS[:4] + ("l9",), xy=XY[[0, 1, 2, 3, 8]],
               blunders=[("l3", "l9", 9.0)])
    _raises(s, {"l3": 1, "l4": 1, "l9": 1}, "l9", "triangle inequality")


def test_error_mirror_ambiguity_without_hint() -> None:
    _raises(_exact([("l1", "l3"), ("l2", "l3")], ids=IDS[:3], xy=XY[:3]), None, "l3", "mirror")


@pytest.mark.parametrize("bad", [Measurement("l3", "l99", 5.0, 0.01),
                                 Measurement("l42", "l3", 5.0, 0.01)])
def test_error_unknown_id_in_measurements(bad: Measurement) -> None:
    s = _exact()
    broken = Survey(s.ids, s.measurements + (bad,), s.gauge, s.gauge_xy)
    unknown = bad.b if bad.b not in IDS else bad.a
    _raises(broken, LEFT, unknown, "unknown reflector id")


def test_error_unknown_id_in_pair_list() -> None:
    with pytest.raises(MapError, match="l77: unknown reflector id"):
        _exact([("l1", "l77")])


@pytest.mark.parametrize("bad, words", [(Measurement("l3", "l3", 5.0, 0.01), "two different"),
                                        (Measurement("l3", "l4", -1.0, 0.01), "distance_m"),
                                        (Measurement("l3", "l4", 5.0, 0.0), "sigma_m"),
                                        (Measurement("l1", "l2", 3.5, 0.01), "gauge distance")])
def test_error_bad_measurement_values(bad: Measurement, words: str) -> None:
    s = _exact([("l1", "l3"), ("l2", "l3")], ids=IDS[:4], xy=XY[:4])
    with pytest.raises(MapError, match=words):
        initial_map(Survey(s.ids, s.measurements + (bad,), s.gauge, s.gauge_xy), LEFT)
