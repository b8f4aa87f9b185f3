"""The batch engine equals simulate() + segment_metrics() (and step_metrics() for one step) run by run."""

import numpy as np
import pytest

import mckibben as mk
from mckibben.analysis import segment_metrics, step_metrics
from mckibben.control.reference import StepSequence
from mckibben.models.friction import friction_names
from mckibben.models.presets import load_preset
from mckibben.sim.batch import METRICS, simulate_batch
from tests.helpers import FRICTIONS


def _same_summary(b, i, r):
    """Row i of a batch equals the segment summary of the single run r."""
    segs = segment_metrics(r)
    steps = [s for s in segs.segments if not s.zero_size]
    t95 = None if any(s.t95_s is None for s in steps) else segs.summary.slowest_t95_s
    assert b.table["final_x_m"][i] == r.x[-1]
    assert b.table["max_x_m"][i] == r.x.max()
    assert b.table["overshoot_pct"][i] == pytest.approx(segs.summary.worst_overshoot_pct, abs=1e-12)
    assert (np.isnan(b.table["t95_s"][i]) and t95 is None) or b.table["t95_s"][i] == pytest.approx(t95)
    assert bool(b.table["settled"][i]) == segs.summary.settled
    assert b.table["steady_state_error_m"][i] == pytest.approx(segs[-1].steady_state_error_m, abs=1e-15)
    assert bool(b.table["saturated"][i]) == r.saturated
    assert bool(b.table["limit_contact"][i]) == r.limit_contact
    assert b.table["stick_slip_transitions"][i] == r.stick_slip_transitions
    assert bool(b.table["diverged"][i]) == r.diverged
    return segs


def _check(plants, ctls, xds, t_end):
    b = simulate_batch(plants, ctls, xds, t_end=t_end)
    for i, (p, c, xd) in enumerate(zip(plants, ctls, xds)):
        r = mk.simulate(p, c, mk.Step(xd), t_end=t_end)
        segs = _same_summary(b, i, r)
        m = step_metrics(r, x_target=xd, x_start=0.0)
        assert len(segs) == 1 and segs[0].t95_s == m.t95_s and segs[0].settled == m.settled
        assert segs[0].overshoot_pct == pytest.approx(m.overshoot_pct, abs=1e-12)
    return b


def test_batch_matches_single_runs_for_every_law():
    """Every registered law, each through both of the batch's engines: the plant's exact kernel (continuous
    integral law) and the driver (sampled); every controller's batch runs: tests/sim/test_plugins.py."""
    rng = np.random.default_rng(3)
    plants, ctls, xds = [], [], []
    for f in friction_names():
        for k in range(6):
            plants.append(mk.MusclePlant.from_ratios(friction=f, load_ratio=rng.uniform(0.02, 0.2)))
            period = 0.01 if k % 2 else None
            ctls.append(mk.IntegralController(rng.uniform(2, 300), lag=rng.choice([0.0, 0.05]), period=period))
            xds.append(rng.uniform(0.02, 0.075))
    b = _check(plants, ctls, xds, 6.0)
    assert set(b.table) == set(METRICS) and len(b) == len(plants)


def test_batch_runs_the_twin():
    pre = load_preset("metal")
    plants = [pre.plant(m) for m in (0.2, 1.0, 2.0)]
    ctls = [mk.PressureController.from_preset(pre, k) for k in (30.0, 46.7, 90.0)]
    _check(plants, [c.normalised(p) for c, p in zip(ctls, plants)], [0.03] * 3, 5.0)


def test_batch_input_errors():
    p = mk.MusclePlant.from_ratios()
    with pytest.raises(mk.ParameterError, match="non-empty and of equal length"):
        simulate_batch([p], [], 0.07, t_end=1.0)
    with pytest.raises(mk.ParameterError, match=r"`x_d\[0\]` must lie in \(0, 0.1\) m; got 0.2"):
        simulate_batch([p], [mk.IntegralController(10.0)], 0.2, t_end=1.0)
    with pytest.raises(mk.ParameterError, match="not supported by the batch engine"):
        simulate_batch([p], [mk.IntegralController(10.0, lag_on="reference")], 0.07, t_end=1.0)
    with pytest.raises(mk.ParameterError, match="exactly one of `x_d` and `reference`; got both"):
        simulate_batch([p], [mk.IntegralController(10.0)], 0.07, reference=mk.Step(0.05), t_end=1.0)
    with pytest.raises(mk.ParameterError, match="exactly one of `x_d` and `reference`; got neither"):
        simulate_batch([p], [mk.IntegralController(10.0)], t_end=1.0)
    with pytest.raises(mk.ParameterError, match=r"`levels\[1\]` must lie in"):
        simulate_batch([p], [mk.IntegralController(10.0)], reference=StepSequence((0, 1), (0.02, 0.3)), t_end=2.0)
    with pytest.raises(mk.ParameterError, match=r"`controllers\[1\].period` must be shorter than t_end = 1 s"):
        simulate_batch([p, p], [mk.IntegralController(10.0), mk.IntegralController(10.0, period=2.0)], 0.07, t_end=1.0)


def test_batch_measures_every_step_of_a_staircase_from_its_own_change():
    ref = StepSequence((0.0, 3.0, 7.0), (0.02, 0.07, 0.03))
    plants = [mk.MusclePlant.from_ratios(friction=f, load_ratio=0.1) for f in FRICTIONS]
    ctls = [mk.IntegralController(k) for k in (10.0, 20.0, 40.0, 15.0)]
    b = simulate_batch(plants, ctls, reference=ref, t_end=11.0)
    for i, (p, c) in enumerate(zip(plants, ctls)):
        segs = _same_summary(b, i, mk.simulate(p, c, ref, t_end=11.0))
        assert len(segs) == 3 and segs[2].t_start_s == 7.0
    # t95 now counts from each step's instant: a step at 7 s cannot need more than the 4 s left.
    assert np.all(np.isnan(b.table["t95_s"]) | (b.table["t95_s"] < 4.0))


def test_batch_twin_up_and_down_steps():
    pre = load_preset("metal")
    ref = StepSequence((0.0, 3.0, 7.0), (0.01, 0.05, 0.01))
    plants = [pre.plant(m) for m in (0.2, 2.0)]
    ctls = [mk.PressureController.from_preset(pre).normalised(p) for p in plants]
    b = simulate_batch(plants, ctls, reference=ref, t_end=11.0)
    for i, (p, c) in enumerate(zip(plants, ctls)):
        _same_summary(b, i, mk.simulate(p, c, ref, t_end=11.0))
