"""The batch engine equals simulate() + step_metrics() run by run."""

import numpy as np
import pytest

import mckibben as mk
from mckibben.analysis import step_metrics
from mckibben.models.presets import load_preset
from mckibben.sim.batch import METRICS, simulate_batch
from tests.helpers import FRICTIONS


def _check(plants, ctls, xds, t_end):
    b = simulate_batch(plants, ctls, xds, t_end=t_end)
    for i, (p, c, xd) in enumerate(zip(plants, ctls, xds)):
        r = mk.simulate(p, c, mk.Step(xd), t_end=t_end)
        m = step_metrics(r, x_target=xd, x_start=0.0)
        assert b.table["final_x_m"][i] == m.final_x_m
        assert b.table["max_x_m"][i] == m.max_x_m
        assert b.table["overshoot_pct"][i] == pytest.approx(m.overshoot_pct, abs=1e-12)
        assert (np.isnan(b.table["t95_s"][i]) and m.t95_s is None) or b.table["t95_s"][i] == pytest.approx(m.t95_s)
        assert bool(b.table["settled"][i]) == m.settled
        assert bool(b.table["saturated"][i]) == m.saturated
        assert bool(b.table["limit_contact"][i]) == m.limit_contact
        assert b.table["stick_slip_transitions"][i] == m.stick_slip_transitions
    return b


def test_batch_matches_single_runs_for_every_law():
    rng = np.random.default_rng(3)
    plants, ctls, xds = [], [], []
    for f in FRICTIONS:
        for _ in range(6):
            plants.append(mk.MusclePlant.from_ratios(friction=f, load_ratio=rng.uniform(0.02, 0.2)))
            period = 0.01 if rng.uniform() < 0.3 else None
            ctls.append(mk.IntegralController(rng.uniform(2, 300), lag=rng.choice([0.0, 0.05]), period=period))
            xds.append(rng.uniform(0.02, 0.075))
    b = _check(plants, ctls, xds, 6.0)
    assert set(b.table) == set(METRICS) and len(b) == len(plants)


def test_batch_runs_the_twin():
    pre = load_preset("metal")
    plants = [pre.plant(m) for m in (0.2, 1.0, 2.0)]
    ctls = [pre.controller(k) for k in (30.0, 46.7, 90.0)]
    _check(plants, [c.normalised(p) for c, p in zip(ctls, plants)], [0.03] * 3, 5.0)


def test_batch_input_errors():
    p = mk.MusclePlant.from_ratios()
    with pytest.raises(mk.ParameterError, match="non-empty and of equal length"):
        simulate_batch([p], [], 0.07, t_end=1.0)
    with pytest.raises(mk.ParameterError, match=r"`x_d\[0\]` must lie in \(0, 0.1\) m; got 0.2"):
        simulate_batch([p], [mk.IntegralController(10.0)], 0.2, t_end=1.0)
    with pytest.raises(mk.ParameterError, match="not supported by the batch engine"):
        simulate_batch([p], [mk.IntegralController(10.0, lag_on="reference")], 0.07, t_end=1.0)
