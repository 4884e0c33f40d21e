"""Graph optimization of the reflector map (paper Eqs. 4-13) and its covariance."""

from __future__ import annotations

import numpy as np
import pytest

from twin.core.distance_graph import DistanceGraph
from twin.core.initial_map import initial_map
from twin.core.map_covariance import marginal_covariances
from twin.core.mapping import SolverConfig, build_map, optimize_map
from twin.core.survey import MapError, simulate_survey

IDS = ("l1", "l2", "l3", "l4", "l5", "l6", "l7", "l8", "l9")
XY = np.array([[0.0, 0.0], [2.676, 0.0], [6.249, 1.135], [6.630, 7.979], [6.986, 9.956],
               [4.284, 13.954], [0.378, 12.150], [-0.935, 6.823], [-1.186, 2.822]])
LEFT = {i: 1 for i in IDS[2:]}
FREE = slice(2, None)


def paper_survey(seed: int, sigma_m: float = 0.01, **kw):
    return simulate_survey(IDS, XY, np.random.default_rng(seed), sigma_m=sigma_m, **kw)


def random_site(n: int, seed: int) -> tuple[list[str], np.ndarray, dict[str, int]]:
    """n reflectors on a jittered 6 m grid (no near-coincident pairs), gauge r0-r1."""
    rng = np.random.default_rng(seed)
    k = int(np.ceil(np.sqrt(n)))
    grid = np.stack(np.meshgrid(np.arange(k), np.arange(k)), -1).reshape(-1, 2)[:n] * 6.0
    xy = grid + rng.uniform(-2.0, 2.0, size=grid.shape)
    ids = [f"r{i}" for i in range(n)]
    u = xy[1] - xy[0]
    cross = u[0] * (xy[:, 1] - xy[0, 1]) - u[1] * (xy[:, 0] - xy[0, 0])
    return ids, xy, {ids[i]: int(np.sign(cross[i])) for i in range(2, n)}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_jacobian_matches_finite_differences(seed: int) -> None:
    s = paper_survey(seed)
    g = DistanceGraph(s)
    x = g.pack(XY) + np.random.default_rng(seed).normal(0, 0.3, size=2 * g.n_free)
    jac = g.jacobian(x).toarray()
    fd = np.empty_like(jac)
    for k in range(len(x)):
        e = np.zeros_like(x)
        e[k] = 1e-6
        fd[:, k] = (g.residuals(x + e) - g.residuals(x - e)) / 2e-6
    np.testing.assert_allclose(jac, fd, rtol=1e-6, atol=1e-4)  # entries are O(100) (1/sigma)


def test_noise_free_survey_gives_the_truth_exactly() -> None:
    res = build_map(paper_survey(0, sigma_m=1e-9), LEFT)
    np.testing.assert_allclose(res.optimized_xy_m, XY, atol=1e-7)
    assert res.rms_m < 1e-8 and res.method == "lm" and res.loss == "linear"


@pytest.mark.parametrize("seed", range(8))
def test_optimized_map_beats_the_initial_map(seed: int) -> None:
    res = build_map(paper_survey(seed), LEFT)
    e0 = np.hypot(*(res.initial_xy_m - XY).T)[FREE].mean()
    e1 = np.hypot(*(res.optimized_xy_m - XY).T)[FREE].mean()
    assert e1 < e0, (e0, e1)


def _gauss_newton(ids, measurements, gauge_xy, x0_xy, iters: int = 50) -> np.ndarray:
    """Independent dense Gauss-Newton on sum(((|pa - pb| - d) / s)^2), gauge fixed."""
    index = {n: i for i, n in enumerate(ids)}
    free = [i for i in range(len(ids)) if i >= 0 and ids[i] not in gauge_xy]
    col = {i: k for k, i in enumerate(free)}
    xy = np.array(x0_xy, dtype=float)
    for g, p in gauge_xy.items():
        xy[index[g]] = p
    for _ in range(iters):
        rows, res = [], []
        for m in measurements:
            a, b = index[m.a], index[m.b]
            diff = xy[a] - xy[b]
            dist = np.hypot(*diff)
            row = np.zeros(2 * len(free))
            for i, sign in ((a, 1.0), (b, -1.0)):
                if i in col:
                    row[2 * col[i]:2 * col[i] + 2] = sign * diff / dist / m.sigma_m
            rows.append(row)
            res.append((dist - m.distance_m) / m.sigma_m)
        step = np.linalg.lstsq(np.array(rows), -np.array(res), rcond=None)[0]
        xy[free] += step.reshape(-1, 2)
    return xy


@pytest.mark.parametrize("seed", [0, 3, 7])
@pytest.mark.parametrize("method", ["lm", "trf", "sparse-lm"])
def test_optimum_agrees_with_an_independent_solver(seed: int, method: str) -> None:
    s = paper_survey(seed)
    res = build_map(s, LEFT, SolverConfig(method=method))
    gauge_xy = dict(zip(s.gauge, s.gauge_xy, strict=True))
    ref = _gauss_newton(s.ids, s.measurements, gauge_xy, res.initial_xy_m)
    np.testing.assert_allclose(res.optimized_xy_m, ref, atol=1e-6)


def test_covariances_are_positive_definite_and_calibrated() -> None:
    m2 = []
    for seed in range(200):
        res = build_map(paper_survey(seed), LEFT)
        for i in range(2, len(IDS)):
            c = res.cov_xy[i]
            np.testing.assert_allclose(c, c.T, rtol=1e-10, atol=1e-16)
            assert np.all(np.linalg.eigvalsh(c) > 0)
            e = res.optimized_xy_m[i] - XY[i]
            m2.append(float(e @ np.linalg.solve(c, e)))
        np.testing.assert_array_equal(res.cov_xy[:2], 0.0)
    m2a = np.array(m2)  # 1400 chi^2(2) samples if calibrated
    assert np.mean(m2a > 11.83) < 0.02  # 3-sigma ellipse, expected 0.27 %
    assert abs(np.mean(m2a) - 2.0) < 0.3  # standard error of the mean ~0.05


def test_block_tridiagonal_covariance_equals_the_dense_inverse() -> None:
    ids, xy, sides = random_site(150, 4)
    s = simulate_survey(ids, xy, np.random.default_rng(4), gauge=("r0", "r1"), max_range_m=15.0)
    g = DistanceGraph(s)
    jac = g.jacobian(g.pack(xy))
    dense = marginal_covariances(jac, dense_max_unknowns=10**6)
    blocks = marginal_covariances(jac, dense_max_unknowns=0, min_block=8)
    np.testing.assert_allclose(blocks, dense, rtol=1e-8, atol=1e-14)
    full = np.linalg.inv((jac.T @ jac).toarray())
    np.testing.assert_allclose(dense[5], full[10:12, 10:12], rtol=1e-8)


@pytest.mark.parametrize("n", [60, 250])
def test_sparse_lm_on_a_larger_site(n: int) -> None:
    ids, xy, sides = random_site(n, n)
    s = simulate_survey(ids, xy, np.random.default_rng(n), gauge=("r0", "r1"), max_range_m=20.0)
    res = build_map(s, sides, SolverConfig(method="sparse-lm"))
    e0 = np.hypot(*(res.initial_xy_m - xy).T)[2:].mean()
    e1 = np.hypot(*(res.optimized_xy_m - xy).T)[2:].mean()
    assert e1 < e0 and res.iterations < 20
    if n <= 60:
        ref = build_map(s, sides, SolverConfig(method="lm", dense_max_unknowns=200))
        np.testing.assert_allclose(res.optimized_xy_m, ref.optimized_xy_m, atol=1e-6)


@pytest.mark.parametrize("loss", ["huber", "soft_l1"])
@pytest.mark.parametrize("pair, offset_m", [(("l4", "l7"), 0.5), (("l3", "l9"), -0.3),
                                             (("l2", "l6"), 0.2)])
def test_robust_mode_names_an_injected_blunder(loss: str, pair: tuple[str, str],
                                               offset_m: float) -> None:
    s = paper_survey(1, blunders=[(*pair, offset_m)])
    res = build_map(s, LEFT, SolverConfig(loss=loss))
    assert {tuple(sorted((m.a, m.b))) for m in res.blunders} == {tuple(sorted(pair))}
    clean = build_map(paper_survey(1), LEFT)
    # Without the blunder the re-solved map is the clean survey's map minus one edge.
    assert np.abs(res.optimized_xy_m - clean.optimized_xy_m).max() < 0.03
    plain = build_map(s, LEFT)
    assert plain.blunders == () and plain.rms_m > res.rms_m


def test_solver_config_errors_are_explained() -> None:
    s = paper_survey(0)
    init = initial_map(s, LEFT)
    with pytest.raises(MapError, match="loss linear"):
        optimize_map(s, init, SolverConfig(method="lm", loss="huber"))
    with pytest.raises(MapError, match="method auto"):
        optimize_map(s, init, SolverConfig(method="gauss"))


@pytest.mark.parametrize("n, seed", [(40, 0), (60, 1), (80, 2)])
def test_our_lm_reaches_an_independent_gauss_newton_optimum(n: int, seed: int) -> None:
    """Both LM variants (dense Cholesky; SuperLU-preconditioned PCG) stop at the optimum of the
    dense lstsq Gauss-Newton above: all converge quadratically to ~1e-10 m, so 1e-8 m (the
    brief's tolerance) has a margin of ~100."""
    ids, xy, sides = random_site(n, seed)
    s = simulate_survey(ids, xy, np.random.default_rng(seed), gauge=("r0", "r1"),
                        max_range_m=15.0)
    init = initial_map(s, sides)
    ref = _gauss_newton(s.ids, s.measurements, dict(zip(s.gauge, s.gauge_xy, strict=True)),
                        init.xy_m, iters=6)
    for method in ("lm", "sparse-lm"):
        res = optimize_map(s, init, SolverConfig(method=method, dense_max_unknowns=2 * n))
        np.testing.assert_allclose(res.optimized_xy_m, ref, rtol=0, atol=1e-8, err_msg=method)
        assert res.iterations <= 6  # Gauss-Newton from the initial map (cm errors): 3-5 steps


def test_joint_covariance_has_the_marginals_on_its_diagonal() -> None:
    """The joint map covariance (the cross terms the fix needs, issue 16) is the same
    (J^T J)^-1 whose 2x2 diagonal blocks are the marginals: equal to rounding."""
    from pathlib import Path

    from twin.mission.maps import survey_map
    from twin.world import load_world

    w = load_world(Path(__file__).resolve().parents[1] / "worlds" / "paper_workshop.yaml")
    m = survey_map(w, 1)
    assert m.cov_joint is not None
    k = len(m.ids)
    blocks = m.cov_joint.reshape(k, 2, k, 2)[np.arange(k), :, np.arange(k), :]
    np.testing.assert_allclose(blocks, m.cov_xy, rtol=1e-8, atol=1e-14)
    # correlated: the cross terms between reflectors are of the marginals' size, not zero
    off = m.cov_joint * (1.0 - np.kron(np.eye(k), np.ones((2, 2))))
    assert np.abs(off).max() > 0.3 * np.abs(m.cov_xy).max()


def test_a_map_file_gives_the_same_joint_covariance(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """``load_map`` re-derives the joint covariance from the file's own survey: the same as
    the solver's (to the positions' write precision, repr: exact)."""
    from pathlib import Path

    from twin.mission.maps import survey_map
    from twin.tools.mapfile import load_map, write_map
    from twin.world import load_world

    w = load_world(Path(__file__).resolve().parents[1] / "worlds" / "paper_workshop.yaml")
    m = survey_map(w, 2)
    write_map(tmp_path / "m.yaml", m, 0.08)
    lm = load_map(tmp_path / "m.yaml")
    assert lm.cov_joint is not None and m.cov_joint is not None
    np.testing.assert_allclose(lm.cov_joint, m.cov_joint, rtol=1e-9, atol=1e-16)
