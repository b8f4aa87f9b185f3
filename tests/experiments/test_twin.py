"""Section 3 on the twin: Table 1, the gain's reading, tuned-once load robustness."""

import pytest

from mckibben.experiments import twin as et
from mckibben.models.presets import load_preset


def test_table1_recomputed():
    rows = {r.name: r for r in et.table1()}
    assert set(rows) == {"rayon", "plastic", "metal"}
    for r in rows.values():
        assert abs(r.f_max_error) < 0.10
        assert 0.30 <= r.max_contraction <= 0.40


def test_rayon_tuned_once_at_1kg_is_stable_for_every_load():
    pre = load_preset("rayon")
    tr = et.tune_gain(pre)
    assert tr.load_kg == 1.0 and tr.step == (0.02, 0.09)
    # The preset carries the gain this rule finds.
    assert tr.k_i == pytest.approx(pre.k_i, rel=0.05)
    assert tr.best.acceptable
    runs = et.load_robustness(pre, k_i=tr.k_i, loads=(1.0, 5.0, 10.0, 15.0))
    for ts in runs:
        m = ts.metrics
        assert ts.acceptable, ts.load_kg
        assert m.settled and not m.diverged and m.overshoot_pct <= et.OVERSHOOT_LIMIT_PCT
        assert abs(m.steady_state_error_m) < 0.5e-3  # the paper reads ~0.5 mm
    t95 = [ts.metrics.t95_s for ts in runs]
    assert t95 == sorted(t95)  # heavier is slower, as on the rig


def test_tuning_without_margin_is_faster_but_the_margin_is_needed():
    pre = load_preset("plastic")
    bare = et.tune_gain(pre, gain_margin=1.0)
    safe = et.tune_gain(pre)
    assert bare.k_i > safe.k_i
    assert not all(ts.acceptable for ts in et.load_robustness(pre, k_i=bare.k_i))
    assert all(ts.acceptable for ts in et.load_robustness(pre, k_i=safe.k_i))


def test_gain_readings():
    pre = load_preset("rayon")
    got = {g.reading: g for g in et.gain_readings(pre)}
    # Literal metres: 0.0075 bar/(m s) would need minutes just to build the holding pressure.
    assert got["metre"].k_i == 0.0075 and min(got["metre"].bounds_s) > 100
    assert all(s.metrics.t95_s is None for s in got["metre"].steps)
    # Millimetres cannot give the reported ~2 s at 15 kg: the pressure cannot rise fast enough.
    assert got["millimetre"].k_i == pytest.approx(7.5)
    assert got["millimetre"].bounds_s[-1] > et.REPORTED_T95_S["rayon"][15.0]
    plastic = {g.reading: g for g in et.gain_readings(load_preset("plastic"))}
    # For the plastic prototype the millimetre reading fits "about 1 s" with no tuning.
    for s in plastic["millimetre"].steps:
        assert s.acceptable and 0.3 < s.metrics.t95_s < 2.0


def test_pressure_build_bound_scales_inversely_with_gain():
    pre = load_preset("rayon")
    a = et.pressure_build_bound(pre, load_kg=15.0, k_i=10.0)
    b = et.pressure_build_bound(pre, load_kg=15.0, k_i=20.0)
    assert a == pytest.approx(2 * b) and a > 0
