"""The Section 2.3 experiments: the paper's numbers, the side-by-side table and the map."""

import numpy as np
import pytest

from mckibben.experiments import stability as es


def test_section23_numbers():
    n = es.section23_numbers()
    assert round(n.eq17) == 363 and round(n.eq18, 1) == 24.5 and round(n.eq22, 1) == 9.8
    assert n.linear_viscous_no_lag == pytest.approx(n.eq17, rel=1e-9)
    assert 0.4 < n.lag_reduction_viscous < 0.7
    assert n.linear_textile_lag < n.linear_textile_no_lag < n.eq21


def test_map_checks_the_papers_claims():
    m = es.stability_map("viscous", load_ratios=[0.05, 0.1, 0.2], x_ds=[0.03, 0.05, 0.07, 0.08])
    for name in m.CURVES:
        assert m.increasing("load", name), name
        assert m.increasing("xd", name), name
    xs, ys = m.curve("load", "ki_paper")
    np.testing.assert_allclose(xs, [0.05, 0.1, 0.2])
    _, lin0 = m.curve("load", "ki_linear_no_lag")
    np.testing.assert_allclose(lin0, ys, rtol=1e-9)
    for r in m.versus_load + m.versus_xd:
        assert abs(r.sim_vs_linear) < 0.1


def test_map_without_simulation_has_no_simulated_curve():
    m = es.stability_map("textile", load_ratios=[0.05, 0.1], x_ds=[0.05, 0.07], simulate_bound=False)
    _, ys = m.curve("xd", "ki_simulated")
    assert np.all(np.isnan(ys))
    assert m.versus_load[0].sim_vs_linear is None
    assert not m.increasing("load", "ki_simulated")


def test_near_paper_bound_stays_below_x_max():
    runs = es.near_paper_bound(t_end=10.0)
    lagged = runs["T = 0.05 s"]
    assert lagged.saturated and lagged.x.max() < 0.1
    late = lagged.x[lagged.t > 5.0]
    assert late.max() - late.min() > 0.02  # a large limit cycle: the lagged loop is unstable at 363
