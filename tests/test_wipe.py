"""controllers/wipe.py: the wiping target's offset in the tangent plane."""

import numpy as np
import pytest

from iiwa_wipe.controllers.wipe import WipePattern


def test_strokes_go_back_and_forth_along_their_direction_at_the_peak_speed():
    w = WipePattern(pattern="strokes", amplitude_m=0.04, speed_mps=0.05, direction_deg=90.0)
    t = np.linspace(0.0, 10.0, 20001)
    offsets = np.array([w.offset(s) for s in t])
    assert np.allclose(offsets[:, 0], 0.0, atol=1e-15)  # along t2 only
    assert offsets[:, 1].max() == pytest.approx(0.04, rel=1e-4) and offsets[:, 1].min() == pytest.approx(
        -0.04, rel=1e-4
    )
    speed = np.abs(np.diff(offsets[:, 1])) / np.diff(t)
    assert speed.max() == pytest.approx(0.05, rel=1e-3)


def test_a_circle_keeps_its_radius_about_its_centre_and_starts_at_the_start_point():
    w = WipePattern(pattern="circle", amplitude_m=0.03, speed_mps=0.05)
    assert np.allclose(w.offset(0.0), 0.0)
    centre = np.array([0.03, 0.0])
    for s in np.linspace(0.01, 5.0, 50):
        assert np.linalg.norm(w.offset(s) - centre) == pytest.approx(0.03)


def test_none_and_the_time_before_the_wipe_give_no_offset_and_bad_patterns_are_refused():
    assert np.allclose(WipePattern(pattern="none").offset(3.0), 0.0)
    assert np.allclose(WipePattern().offset(-1.0), 0.0)
    with pytest.raises(ValueError, match="must be 'none', 'strokes' or 'circle'"):
        WipePattern(pattern="zigzag")
    with pytest.raises(ValueError, match="must be > 0"):
        WipePattern(pattern="strokes", amplitude_m=0.0)
