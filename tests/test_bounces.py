"""The bounce counts' blocks (sim/bounces.py) on synthetic contact flags and gaps with known answers."""

import numpy as np
import pytest

from iiwa_wipe.sim.bounces import count_impacts, impact_onsets, sensor_bounces, separations, strict_bounces

DT = 0.00025


def contact_from(pattern):
    """pattern: list of (in_contact, steps)."""
    return np.concatenate([np.full(n, c, dtype=bool) for c, n in pattern])


def test_short_or_shallow_separations_are_the_same_impact():
    c = contact_from([(0, 100), (1, 40), (0, 4), (1, 40), (0, 40), (1, 100)])
    gap = np.where(c, 0.0, 1e-4)  # 0.1 mm separations
    # the 1 ms separation is below a 2 ms debounce; the 10 ms one is an impact
    assert count_impacts(c, gap, DT, 0.002, 1e-5) == 2
    assert count_impacts(c, gap, DT, 0.0005, 1e-5) == 3
    shallow = np.where(c, 0.0, 2e-6)  # 2 um: below the separation gap, however long
    assert count_impacts(c, shallow, DT, 0.002, 1e-5) == 1
    assert count_impacts(c, shallow, DT, 0.002, 0.0) == 2
    assert count_impacts(np.zeros(50, bool), np.ones(50), DT, 0.002, 1e-5) == 0


def test_separations_include_the_trailing_one():
    c = contact_from([(0, 10), (1, 5), (0, 3), (1, 5), (0, 7)])
    gap = np.arange(c.size) * 1e-6
    seps = separations(c, gap)
    assert [(a, n) for a, n, _ in seps] == [(15, 3), (23, 7)]
    assert seps[-1][2] == pytest.approx(29e-6)


def test_impact_onsets_are_the_steps_where_counted_impacts_begin():
    c = contact_from([(0, 100), (1, 40), (0, 4), (1, 40), (0, 40), (1, 100)])
    gap = np.where(c, 0.0, 1e-4)
    assert impact_onsets(c, gap, DT, 0.002, 1e-5) == [100, 224]  # the 1 ms separation is no new impact
    assert impact_onsets(c, gap, DT, 0.0005, 1e-5) == [100, 144, 224]
    assert impact_onsets(np.zeros(50, bool), np.ones(50), DT, 0.002, 1e-5) == []
    trailing = contact_from([(0, 10), (1, 50), (0, 40)])  # a lift at the end is no impact
    assert impact_onsets(trailing, np.where(trailing, 0.0, 1e-4), DT, 0.002, 1e-5) == [10]


def test_strict_counts_every_onset():
    c = contact_from([(0, 100), (1, 40), (0, 1), (1, 40), (0, 4), (1, 100)])
    assert strict_bounces(c) == (3, False)
    assert strict_bounces(contact_from([(0, 10), (1, 50)])) == (1, True)
    assert strict_bounces(contact_from([(0, 10), (1, 50), (0, 1)])) == (1, False)  # lifted at the last step
    gap = np.where(c, 0.0, 2e-6)  # the gap rule forgives both shallow separations
    assert count_impacts(c, gap, DT, 0.002, 1e-5) == 1


def test_sensor_sees_losses_longer_than_its_sample_and_ignores_the_tare():
    weight = -6.5  # the tool's weight as the raw sensor reads it: tared away
    per = 4  # 1 kHz samples of 0.25 ms physics steps
    pressed = contact_from([(0, 400), (1, 200), (0, 8), (1, 200)])  # a 2 ms loss: 2 whole samples at 0 N
    wrist = np.where(pressed, 10.0, 0.0) + weight
    first = int(np.flatnonzero(pressed)[0])
    assert sensor_bounces(wrist, first, DT, 1000.0, 0.1875) == (2, False)
    blink = contact_from([(0, 400), (1, 202), (0, 2), (1, 200)])  # 0.5 ms: inside one sample, whose mean stays 5 N
    assert sensor_bounces(np.where(blink, 10.0, 0.0) + weight, first, DT, 1000.0, 0.1875) == (1, True)
    faint = contact_from([(0, 400), (1, 400)])  # 0.1 N of contact: below three times the noise floor
    assert sensor_bounces(np.where(faint, 0.1, 0.0) + weight, first, DT, 1000.0, 0.1875) == (0, False)
    lifted = contact_from([(0, 400), (1, 400), (0, 4 * per)])
    assert sensor_bounces(np.where(lifted, 10.0, 0.0) + weight, first, DT, 1000.0, 0.1875) == (1, False)
    assert sensor_bounces(wrist, None, DT, 1000.0, 0.1875) == (0, False)
