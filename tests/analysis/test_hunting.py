"""The hunting detector: synthetic cycles of known count, noise, transients, offsets, a simulated stick-slip cycle."""

import math

import numpy as np
import pytest

from mckibben.analysis import Hunting, detect_hunting, hunting_cycles
from mckibben.analysis.hunting import HUNTING_FLOOR, NOISE_FACTOR, robust_noise_std
from mckibben.errors import ParameterError

LEVEL = 0.05  # m
A = 1e-3  # m, half the peak-to-peak of the synthetic cycles


def _sine(periods, samples_per_period=200, amp=A, level=LEVEL):
    t = np.linspace(0.0, periods, periods * samples_per_period + 1)  # period 1 s, ends on a whole period
    return t, level + amp * np.sin(2.0 * np.pi * t)


def _sawtooth(periods, samples_per_period=200, amp=A, level=LEVEL):
    """Slow rise from -amp to +amp, then an instant drop: the shape of a stick-slip creep and slip."""
    t = np.linspace(0.0, periods, periods * samples_per_period + 1)
    return t, level + amp * (2.0 * (t % 1.0) - 1.0)


@pytest.mark.parametrize("shape", [_sine, _sawtooth])
@pytest.mark.parametrize("periods", [1, 4, 7])
def test_known_cycles_are_counted_exactly(shape, periods):
    _, x = shape(periods)
    assert hunting_cycles(x, LEVEL, A) == periods


@pytest.mark.parametrize("shape", [_sine, _sawtooth])
def test_noise_below_the_amplitude_counts_the_same(shape):
    _, x = shape(6)
    noisy = x + np.random.default_rng(1).normal(0.0, A / 10.0, x.size)
    assert hunting_cycles(noisy, LEVEL, A) == 6
    # Without hysteresis the same noise would flip the phase many times at each crossing.
    raw = np.sign(noisy - LEVEL)
    assert np.count_nonzero(np.diff(raw[raw != 0])) > 2 * 6 * 2


def test_partial_last_excursion_is_not_a_cycle():
    t = np.linspace(0.0, 1.75, 351)  # high, low, high, then stuck low at the end
    x = LEVEL + A * np.sin(2.0 * np.pi * t)
    assert hunting_cycles(x, LEVEL, A) == 1
    assert hunting_cycles(x[:-1], LEVEL, A) == 1


def test_band_wider_than_the_cycle_counts_nothing():
    _, x = _sine(5)
    assert hunting_cycles(x, LEVEL, 2.2 * A) == 0
    assert hunting_cycles(x, LEVEL, 1.9 * A) == 5


def _run(x_fn, t_end=10.0, dt=1e-3, level=LEVEL):
    t = np.arange(0.0, t_end + dt / 2, dt)
    return t, x_fn(t), np.full(t.size, level)


def test_detect_sine_in_the_tail_with_noise():
    rng = np.random.default_rng(2)
    t, x, r = _run(lambda t: LEVEL + A * np.sin(2.0 * np.pi * t / 0.5) + rng.normal(0.0, 1e-4, t.size))
    h = detect_hunting(t, x, r)
    assert isinstance(h, Hunting)
    assert h.segments == 1
    assert h.cycles == 10  # the last 5 s of a 0.5 s period
    assert h.hunting
    assert h.period_s == pytest.approx(0.5, abs=5e-3)
    assert 2 * A < h.peak_to_peak < 2 * A + 10e-4


def test_default_amplitude_follows_the_noise():
    rng = np.random.default_rng(3)
    sigma = 2e-4  # the band is NOISE_FACTOR sigma = 2 mm wide, well above the floor
    noise = rng.normal(0.0, sigma, 10001)
    assert robust_noise_std(noise) == pytest.approx(sigma, rel=0.1)
    assert NOISE_FACTOR * sigma > 5 * HUNTING_FLOOR
    t, x, r = _run(lambda t: LEVEL + 8 * sigma * np.sin(2 * np.pi * t / 0.5) + noise)
    assert detect_hunting(t, x, r).cycles == 10  # beyond the +-5 sigma thresholds: every cycle
    t, x, r = _run(lambda t: LEVEL + 2 * sigma * np.sin(2 * np.pi * t / 0.5) + noise)
    h = detect_hunting(t, x, r)  # buried: only a rare 3 sigma noise peak on top of a crest crosses
    assert h.cycles <= 2 and not h.hunting


@pytest.mark.parametrize("sigma", [1e-5, 1e-3, 1e-2])
def test_pure_noise_is_not_hunting(sigma):
    rng = np.random.default_rng(4)
    t, x, r = _run(lambda t: LEVEL + rng.normal(0.0, sigma, t.size), t_end=20.0)
    h = detect_hunting(t, x, r)
    assert h.cycles == 0 and not h.hunting
    assert h.peak_to_peak == 0.0 and math.isnan(h.period_s)


def test_decaying_oscillation_that_dies_early_in_the_tail():
    t, x, r = _run(lambda t: LEVEL + 5e-3 * np.exp(-t / 1.5) * np.sin(2.0 * np.pi * t / 0.5))
    assert 5e-3 * math.exp(-5.0 / 1.5) > HUNTING_FLOOR / 2  # still above the band when the tail opens
    h = detect_hunting(t, x, r)
    assert h.cycles < 3 and not h.hunting
    # over the whole segment the ringing has its cycles, but it decays: no limit cycle
    assert hunting_cycles(x, LEVEL, 2 * HUNTING_FLOOR) >= 3
    assert not detect_hunting(t, x, r, tail_fraction=1.0).hunting


def test_a_cycle_must_be_sustained_over_the_tail():
    """The same cycles, once at constant amplitude, once shrinking to 40 % across the tail (70 % at its middle)."""
    steady = _run(lambda t: LEVEL + 2e-3 * np.sin(2.0 * np.pi * t / 0.5))
    assert detect_hunting(*steady).hunting
    shrink = _run(lambda t: LEVEL + 2e-3 * (1.0 - 0.6 * np.clip((t - 5.0) / 5.0, 0, 1)) * np.sin(2.0 * np.pi * t / 0.5))
    assert not detect_hunting(*shrink).hunting and detect_hunting(*shrink).cycles == 0


def test_constant_offset_is_not_hunting_but_a_cycle_about_it_is():
    rng = np.random.default_rng(5)
    t, x, r = _run(lambda t: LEVEL + 3e-3 + rng.normal(0.0, 1e-5, t.size))
    assert detect_hunting(t, x, r).cycles == 0
    _, y, _ = _run(lambda t: LEVEL + 3e-3 + A * np.sin(2.0 * np.pi * t / 0.5))
    assert detect_hunting(t, y, r).cycles == 10  # counted about the tail's mean, not the reference


def test_segments_and_the_step_share_of_the_amplitude():
    t = np.arange(0.0, 20.0 + 5e-4, 1e-3)
    small = 4e-4 * np.sin(2.0 * np.pi * t / 0.5)  # +-0.4 mm
    for step, counted in ((0.1, 0), (0.01, 20)):  # a 10 cm step makes the band 1 mm wide, a 1 cm one 0.2 mm
        r = np.where(t < 10.0, LEVEL, LEVEL + step)
        x = r + np.where(t >= 10.0, small, 0.0)
        h = detect_hunting(t, x, r)
        assert h.segments == 2
        assert h.cycles == counted // 2  # the last 5 s of the second level
        assert h.hunting == bool(counted)


def test_continuous_reference_and_divergence_examine_nothing():
    t = np.linspace(0.0, 10.0, 10001)
    x = LEVEL + A * np.sin(2.0 * np.pi * t)
    h = detect_hunting(t, x, LEVEL + 0.01 * np.sin(t))
    assert (h.segments, h.cycles, h.hunting) == (0, 0, False)
    y = x.copy()
    y[-100:] = np.nan
    h = detect_hunting(t, y, np.full(t.size, LEVEL))
    assert h.segments == 0 and not h.hunting


@pytest.mark.parametrize("kwargs", [
    dict(amplitude=0.0), dict(amplitude=-1e-3), dict(amplitude=math.nan), dict(tail_fraction=0.0),
    dict(tail_fraction=1.5), dict(min_cycles=0), dict(min_cycles=2.5), dict(min_cycles=True),
])
def test_bad_options_refused(kwargs):
    t, x, r = _run(lambda t: LEVEL + 0.0 * t)
    with pytest.raises(ParameterError, match=next(iter(kwargs))):
        detect_hunting(t, x, r, **kwargs)


def test_bad_arrays_refused():
    t, x, r = _run(lambda t: LEVEL + 0.0 * t)
    with pytest.raises(ParameterError, match="same length"):
        detect_hunting(t, x[:-1], r)
    with pytest.raises(ParameterError, match="increasing"):
        detect_hunting(t[::-1], x, r)
    with pytest.raises(ParameterError, match="x_ref"):
        detect_hunting(t, x, np.where(t > 5, np.nan, r))
    with pytest.raises(ParameterError, match="1-D"):
        detect_hunting(t, np.stack([x, x]), r)
    with pytest.raises(ParameterError, match="amplitude"):
        hunting_cycles(x, LEVEL, 0.0)
    with pytest.raises(ParameterError, match="level"):
        hunting_cycles(x, math.inf, A)
    with pytest.raises(ParameterError, match="at least 3"):
        robust_noise_std([1.0, 2.0])


# -- a real limit cycle in simulation ------------------------------------------------------------------
def _simulate(k_i, **ratios):
    from mckibben.control.integral import IntegralController
    from mckibben.models.plant import MusclePlant
    from mckibben.sim.engine import simulate

    plant = MusclePlant.from_ratios(friction="textile", **ratios)
    return simulate(plant, IntegralController(k_i=k_i), LEVEL, t_end=10.0, dt=1e-3)


def _stick_entries_in_tail(res):
    m = res.mode
    tail = res.t[1:] >= res.t[-1] / 2
    return res.t[1:][(m[1:] == 1) & (m[:-1] == 0) & tail]


def test_stick_slip_cycle_with_stiction_above_kinetic_friction():
    """Static friction 0.3 F_max above kinetic 0.1 F_max, integral action: the mass sticks above and below
    the level in turn (two stick phases a cycle, from the engine's modes)."""
    res = _simulate(10.0, fs_ratio=0.3, fk_ratio=0.1)
    h = detect_hunting(res.t, res.x, res.x_ref)
    sticks = _stick_entries_in_tail(res)
    assert sticks.size >= 6
    assert h.hunting
    assert abs(h.cycles - sticks.size / 2) <= 1
    assert h.period_s == pytest.approx(np.mean(np.diff(sticks[::2])), rel=0.05)
    assert res.counters["stick_slip_transitions"] >= 4 * h.cycles  # stick and slip twice a cycle, whole run


def test_same_plant_hunts_above_its_bound_and_settles_below():
    """Kinetic friction above static (the paper's textile sleeve): a high gain hunts (one stick at the top of
    each cycle, a fall onto the rest stop at its bottom); a low gain settles, with no cycle."""
    high = _simulate(30.0, fs_ratio=0.2, fk_ratio=0.25)
    h = detect_hunting(high.t, high.x, high.x_ref)
    assert h.hunting
    assert abs(h.cycles - _stick_entries_in_tail(high).size) <= 1
    low = _simulate(10.0, fs_ratio=0.2, fk_ratio=0.25)
    h = detect_hunting(low.t, low.x, low.x_ref)
    assert h.cycles == 0 and not h.hunting
    assert _stick_entries_in_tail(low).size == 0
