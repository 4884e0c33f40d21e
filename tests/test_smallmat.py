"""Closed-form small-matrix helpers against numpy.linalg (random SPD, PSD and indefinite)."""

from __future__ import annotations

import numpy as np
import pytest

from twin.core.smallmat import eigvalsh_sym2, eigvalsh_sym3_min, inv_sym3, solve_sym3


def _sym(rng: np.random.Generator, n: int, rank: int | None = None) -> np.ndarray:
    A = rng.normal(size=(n, n if rank is None else rank)) * rng.uniform(0.01, 30.0)
    return A @ A.T if rank is not None else 0.5 * (A + A.T)


@pytest.mark.parametrize("seed", range(20))
def test_inv_and_solve_match_numpy(seed: int) -> None:
    rng = np.random.default_rng(seed)
    A = _sym(rng, 3, rank=3)
    b = rng.normal(size=3)
    np.testing.assert_allclose(inv_sym3(A), np.linalg.inv(A), rtol=1e-9,
                               atol=1e-12 * np.abs(np.linalg.inv(A)).max())
    np.testing.assert_allclose(solve_sym3(A, b), np.linalg.solve(A, b), rtol=1e-8,
                               atol=1e-10 * np.abs(np.linalg.solve(A, b)).max())


def test_inv_singular_raises() -> None:
    A = np.diag([1.0, 2.0, 0.0])
    with pytest.raises(np.linalg.LinAlgError):
        inv_sym3(A)


@pytest.mark.parametrize("seed", range(20))
@pytest.mark.parametrize("rank", [None, 1, 2, 3])
def test_eigenvalues_match_numpy(seed: int, rank: int | None) -> None:
    rng = np.random.default_rng(100 + seed)
    A3 = _sym(rng, 3, rank)
    scale = np.abs(A3).max()
    np.testing.assert_allclose(eigvalsh_sym3_min(A3), np.linalg.eigvalsh(A3)[0],
                               atol=1e-12 * scale, rtol=1e-9)
    A2 = _sym(rng, 2, None if rank is None else min(rank, 2))
    np.testing.assert_allclose(eigvalsh_sym2(A2), np.linalg.eigvalsh(A2),
                               atol=1e-12 * np.abs(A2).max(), rtol=1e-9)


def test_eigenvalues_of_diagonal_and_repeated() -> None:
    assert eigvalsh_sym3_min(np.diag([3.0, -1.0, 2.0])) == -1.0
    np.testing.assert_allclose(eigvalsh_sym3_min(np.full((3, 3), 1.0)), 0.0, atol=1e-14)
    np.testing.assert_allclose(eigvalsh_sym2(np.eye(2) * 4.0), (4.0, 4.0))
