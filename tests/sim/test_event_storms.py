"""A tripped event guard is never silent: simulate() and simulate_batch() both say so."""

import warnings

import numpy as np
import pytest

import mckibben as mk
from mckibben.sim.batch import simulate_batch


def _hunting():
    # Coulomb stiction, a very light load and no lag: the load hunts around
    # the target; over one 100 s output step that is far more than 200 events.
    return mk.MusclePlant.from_ratios(friction="coulomb", load_ratio=0.01), mk.IntegralController(k_i=10.0, lag=0.0)


def test_simulate_warns_and_counts_an_event_storm():
    plant, ctl = _hunting()
    with pytest.warns(mk.SimulationWarning, match="event guard tripped in 1 output step"):
        res = mk.simulate(plant, ctl, mk.Step(0.07), t_end=100.0, dt=100.0)
    assert res.counters["event_storms"] == 1
    assert any("event guard" in w for w in res.warnings)


def test_the_same_run_on_a_fine_grid_has_no_storm():
    plant, ctl = _hunting()
    with warnings.catch_warnings():
        warnings.simplefilter("error", mk.SimulationWarning)
        res = mk.simulate(plant, ctl, mk.Step(0.07), t_end=5.0)
    assert res.counters["event_storms"] == 0


def test_simulate_batch_reports_storms_per_run_and_warns_once():
    plant, ctl = _hunting()
    calm = mk.MusclePlant.from_ratios(friction="viscous")
    with pytest.warns(mk.SimulationWarning, match=r"event guard tripped in 1 of 2 run\(s\)") as rec:
        b = simulate_batch([plant, calm], [ctl, ctl], 0.07, t_end=100.0, dt=100.0)
    assert len([w for w in rec if issubclass(w.category, mk.SimulationWarning)]) == 1
    np.testing.assert_array_equal(b.table["event_storms"], [1.0, 0.0])


def test_simulate_batch_without_storms_does_not_warn():
    plant = mk.MusclePlant.from_ratios(friction="viscous")
    with warnings.catch_warnings():
        warnings.simplefilter("error", mk.SimulationWarning)
        b = simulate_batch([plant], [mk.IntegralController(k_i=10.0)], 0.07, t_end=2.0)
    assert b.table["event_storms"][0] == 0.0
