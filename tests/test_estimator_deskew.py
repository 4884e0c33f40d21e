"""The mission's estimator de-skews scans with the odometry twist (issue 11 item 2): an update
with the twist equals an update on the scans de-skewed beforehand, and differs from one without
it when the scans carry per-beam times; ideal scans (no per-beam times) are unaffected. And its
control-rate prediction on floats is the ``predict_step`` chain (issue 18)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from synthetic import EXTRINSICS, paper_map, paper_world, synth_robot_scans

from twin.core.deskew import deskew
from twin.core.localizer import PoseEstimate
from twin.robot.estimator import Estimator, EstimatorConfig

T_TRUE = np.array([3.35, 3.86, 1.5708])
TWIST = (0.5, 0.0, 0.3)  # base frame while scanning: the mission's driving limits (m/s, rad/s)


def _estimator() -> Estimator:
    # the range-noise check (twin.core.range_noise) reads the wall beams, which the twist
    # path leaves raw and a pre-deskewed scan does not: off, so both see the same noise
    cfg = EstimatorConfig()
    loc = cfg.localizer
    cfg = dataclasses.replace(cfg, localizer=dataclasses.replace(
        loc, detection=dataclasses.replace(loc.detection, noise_check=False)))
    est = Estimator(paper_map(), EXTRINSICS, cfg)
    cov = np.diag([0.01**2, 0.01**2, np.radians(0.5) ** 2])
    est.reset_to(PoseEstimate(*T_TRUE, cov, "ok", (), 0.0, 0), 0.0)
    return est


def _scans(with_times: bool) -> list:  # type: ignore[type-arg]
    scans = synth_robot_scans(paper_world(), T_TRUE, np.random.default_rng(5))
    if not with_times:
        return scans
    n = len(scans[0].ranges_m)
    tau = (np.arange(n) - (n - 1)) / (n * 50.0)  # one 50 Hz revolution ending at the stamp
    return [dataclasses.replace(s, beam_time_s=tau) for s in scans]


def test_update_with_the_twist_equals_update_on_deskewed_scans() -> None:
    scans = _scans(with_times=True)
    a, b, c = _estimator(), _estimator(), _estimator()
    a.update(scans, TWIST)
    ext = {e.name: e.T_base_scanner for e in EXTRINSICS}
    b.update([deskew(s, TWIST, ext[s.scanner]) for s in scans])
    c.update(scans)
    np.testing.assert_allclose(a.pose, b.pose, rtol=0, atol=1e-12)
    # at 0.5 m/s and 0.3 rad/s over 20 ms a beam moves by up to 1 cm: the skew must show
    assert float(np.abs(a.pose - c.pose).max()) > 1e-5


@pytest.mark.numeric
def test_ideal_scans_are_not_touched() -> None:
    scans = _scans(with_times=False)
    a, b = _estimator(), _estimator()
    a.update(scans, TWIST)
    b.update(scans)
    np.testing.assert_array_equal(a.pose, b.pose)


@pytest.mark.numeric
def test_predictions_on_floats_equal_the_predict_step_chain() -> None:
    """The estimator predicts on floats and builds the state's arrays only when it is read
    (twin.core.ekf.predict_flat): whether or not it is read in between, and across a scan
    update, the state is the chain of ``predict_step`` calls bit for bit."""
    from twin.core.ekf import predict_step

    rng = np.random.default_rng(3)
    lazy, eager = _estimator(), _estimator()
    ref = eager.state
    scans = _scans(with_times=False)
    for k in range(120):
        v, w, dt = rng.normal(0.0, 0.3, 2), float(rng.normal(0.0, 0.2)), 0.02
        lazy.predict(v, w, dt)
        ref = predict_step(ref, v, w, dt, lazy.config.ekf)
        if k % 7 == 0:  # read now and then, as the controller and the recorder do
            np.testing.assert_array_equal(lazy.pose, ref.T_map_base)
        if k == 60:  # a scan update in between starts the floats from its state
            eager.state = ref
            lazy.update(scans)
            eager.update(scans)
            ref = eager.state
    np.testing.assert_array_equal(lazy.state.T_map_base, ref.T_map_base)
    np.testing.assert_array_equal(lazy.state.cov, ref.cov)
    assert lazy.state.t_s == ref.t_s
