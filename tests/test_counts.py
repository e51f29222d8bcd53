"""The master's encoder tracks (omms.system.counts): prediction, late data, restarts."""
import numpy as np

from omms.system.counts import EncoderTrack, full_tick


def test_full_tick_recovers_the_tick_from_its_low_byte():
    for k in (0, 5, 255, 256, 1000, 70000):
        for age in (0, 1, 7, 255):
            if k - age >= 0:
                assert full_tick((k - age) & 0xFF, k) == k - age


def test_observed_ticks_are_exact_and_gaps_follow_a_constant_rate():
    tr = EncoderTrack()
    assert tr.predict(0) == 0.0                  # nothing known: at rest, at power-up
    tr.observe(0, 100)
    assert tr.predict(3) == 100                  # one count: no rate yet
    tr.observe(1, 130)
    assert tr.predict(1) == 130
    assert tr.predict(2) == 160 and tr.predict(4) == 220
    # A late STATUS (of tick 3, arriving at tick 4) is still data about tick 3.
    tr.observe(3, 200)
    assert tr.predict(4) == 200 + (200 - 130) / 2
    # Older than what is known, or a duplicate: ignored.
    tr.observe(2, 10**6)
    tr.observe(3, 10**6)
    assert tr.predict(3) == 200


def test_a_long_silence_holds_the_count():
    tr = EncoderTrack(horizon=10)
    tr.observe(0, 0)
    tr.observe(1, 50)
    assert tr.predict(11) == 50 + 50 * 10
    assert tr.predict(12) == 50                  # silent past the horizon: stopped


def test_a_restart_is_re_based_on_the_prediction():
    # A motor turning at 40 counts a tick; its slave restarts between ticks 5 and 6 and
    # counts from 0 again: at tick 6 it reports 15 (15 counts since its restart).
    true = 40 * np.arange(12)
    tr = EncoderTrack()
    for k in range(6):
        tr.observe(k, int(true[k]))
    restart_at = true[6] - 15
    tr.observe(6, 15, restarted=True)
    assert tr.predict(6) == true[5] + 40         # the prediction, not 15
    for k in range(7, 12):
        tr.observe(k, int(true[k] - restart_at))
        # Continuous from then on, off by the prediction's error at the restart: none
        # here, the rate being constant.
        assert tr.predict(k) == true[k]
    # An accelerating motor: the error is the acceleration times the gap squared.
    acc = 3.0                                    # counts per tick^2
    true = 0.5 * acc * np.arange(12) ** 2
    tr = EncoderTrack()
    for k in range(6):
        tr.observe(k, true[k])
    tr.observe(6, 0.0, restarted=True)           # restarts exactly at tick 6
    assert abs((tr.predict(6) - true[6]) - (-acc)) < 1e-12


def test_a_wrapping_counter_is_unwrapped():
    # int32 counts near the top, moving up by 10**9 a tick: the counter wraps.
    true = [2**31 - 3 * 10**9 + 10**9 * k for k in range(8)]
    wire = [((c + 2**31) % 2**32) - 2**31 for c in true]
    assert min(wire) < 0 < max(wire)
    tr = EncoderTrack()
    for k, c in enumerate(wire):
        tr.observe(k, c)
        assert tr.predict(k) == true[k]
