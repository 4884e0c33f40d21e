"""plan/mapcov.py: the predicted map covariance is cached by content, never by object id."""

from __future__ import annotations

import numpy as np

from twin.plan import mapcov
from twin.plan.mapcov import SurveyModel, map_covariance

S = np.array([0, 1, 2, 3], dtype=np.intp)


def _layout(spread_m: float) -> np.ndarray:
    """Four candidates: the 2.7 m gauge 0-1 and two reflectors ``spread_m`` away from it."""
    return np.array([[0.0, 0.0], [2.7, 0.0], [1.0, spread_m], [2.0, -spread_m]], float)


def _fresh(xy: np.ndarray) -> np.ndarray:
    """The covariance computed with an empty cache (the reference)."""
    saved = dict(mapcov._CACHE)
    mapcov._CACHE.clear()
    try:
        return map_covariance(xy, S, SurveyModel(0.002, 0.0, None, (0, 1)))
    finally:
        mapcov._CACHE.clear()
        mapcov._CACHE.update(saved)


def test_layouts_made_and_freed_in_turn_get_their_own_covariance() -> None:
    """Two layouts, each with its own survey model created and freed in turn (CPython hands the
    freed model's id to the next one): the second must not get the first one's covariance."""
    mapcov._CACHE.clear()
    got = []
    for spread in (3.0, 9.0):
        model = SurveyModel(0.002, 0.0, None, (0, 1))
        got.append(map_covariance(_layout(spread), S, model))
        del model
    want = [_fresh(_layout(s)) for s in (3.0, 9.0)]
    # far reflectors triangulate worse: the two layouts' covariances really differ
    assert np.trace(want[1][3]) > 2.0 * np.trace(want[0][3])
    for g, ref in zip(got, want, strict=True):
        # same inputs, same arithmetic: equal to rounding only
        np.testing.assert_allclose(g, ref, rtol=1e-12, atol=0.0)


def test_one_model_two_layouts_same_indices() -> None:
    """The same model object and the same candidate indices at other coordinates."""
    mapcov._CACHE.clear()
    model = SurveyModel(0.002, 0.0, None, (0, 1))
    a = map_covariance(_layout(3.0), S, model)
    b = map_covariance(_layout(9.0), S, model)
    np.testing.assert_allclose(a, _fresh(_layout(3.0)), rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(b, _fresh(_layout(9.0)), rtol=1e-12, atol=0.0)
    assert map_covariance(_layout(3.0), S, model) is a  # the cache still serves a repeat
