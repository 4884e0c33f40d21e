"""The video's frames and stills as a mission observer (twin.mission.frames): one frame per
period of simulated time at the control tick that reaches it, one still per finished station."""

from __future__ import annotations

import pytest

from twin.mission.frames import FrameObserver


def test_frames_at_the_rate_and_stills_per_station() -> None:
    sim = object()  # the observer only hands it on
    frames: list[float] = []
    stills: list[str] = []
    obs = FrameObserver(sim, lambda s, t: frames.append(t), 10.0,  # type: ignore[arg-type]
                        lambda s, st: stills.append(st))
    for k in range(1, 51):  # 1 s of 50 Hz ticks
        obs.on_tick(k * 0.02)
    # 10 Hz over (0, 1] s: the first tick (the frame due at 0 s), then the ticks at 0.1, 0.2,
    # ... 1.0 s (the 0.02 s steps hit them up to rounding, which the 1e-9 s slack absorbs)
    assert frames == pytest.approx([0.02] + [0.1 * k for k in range(1, 11)], abs=1e-12)
    obs.on_station_end(1.0, "S1")
    obs.on_station_end(2.0, "S2")
    assert stills == ["S1", "S2"]
    with pytest.raises(ValueError, match="rate_hz"):
        FrameObserver(sim, lambda s, t: None, 0.0)  # type: ignore[arg-type]
