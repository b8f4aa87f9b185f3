"""The claims of Section 2.2 about Fig. 1, computed."""

import numpy as np
import pytest

from mckibben.experiments import fig1a, fig1b, fig1c, fig1d


@pytest.fixture(scope="module")
def panel_a():
    return {c.value: c for c in fig1a().curves}


def test_fig1a_ki10_is_the_good_compromise(panel_a):
    m10 = panel_a[10.0].metrics
    assert m10.overshoot_pct < 3.0
    assert m10.t95_s < panel_a[2.0].metrics.t95_s
    assert m10.t95_s < panel_a[5.0].metrics.t95_s
    assert panel_a[50.0].metrics.overshoot_pct > m10.overshoot_pct
    for c in panel_a.values():
        assert not c.metrics.saturated and not c.metrics.limit_contact


def test_fig1b_no_instability_over_loads():
    for c in fig1b().curves:
        assert not c.metrics.diverged
        assert np.all(c.result.x <= 0.1)
    # heavier loads overshoot less (Section 2.2: overshoot depends on load)
    os = [c.metrics.overshoot_pct for c in fig1b().curves]
    assert all(a >= b for a, b in zip(os, os[1:]))


def test_fig1c_textile_law():
    p = fig1c()
    f = p.friction_ratio
    v = p.speed
    pos = v > 0
    np.testing.assert_allclose(f[pos], 0.7 - 0.6 * np.exp(-v[pos] / 0.15), rtol=1e-12)
    np.testing.assert_allclose(f[~pos & (v < 0)], -(0.7 - 0.6 * np.exp(v[v < 0] / 0.15)), rtol=1e-12)
    assert f[pos][0] == pytest.approx(0.1, abs=0.03)  # starts near F_s
    assert f[-1] == pytest.approx(0.7, abs=0.01)
    assert np.all(np.diff(f[v > 0]) > 0)  # kinetic friction grows with speed


def test_fig1d_converges_and_stays():
    c = fig1d().curves[0]
    res = c.result
    inside = np.abs(res.x - 0.07) <= 2e-4
    after6 = res.t >= 6.0
    assert np.all(inside[after6])
    first = np.argmax(inside & (np.cumsum(~inside[::-1])[::-1] == 0))
    assert res.t[first] < 6.0
    assert 0 < c.metrics.stick_slip_transitions < 100
    assert c.metrics.settled
