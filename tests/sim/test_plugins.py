"""Every friction law x every registered controller runs in simulate; every controller in the batch agrees.

Parametrised lists: adding a law to the friction registry or a controller
to the controller registry adds its cases here with no edit.

The batch is compared with simulate for every controller on one law
(:data:`BATCH_LAW`) and on the twin; every law's batch runs (both of its
engines: the plant's exact kernel and the driver) are compared in
tests/sim/test_batch.py. The batch's own code packs the plant's rows and the
controller's rows apart (``sim.batch._run_group``) and calls the pair's
driver, the one simulate compiles and runs here for every pair: what is
pair-specific in a batch kernel is that driver, so a batch kernel per pair (a
parallel loop, the slowest kernel of all to compile) checked little more.
"""

import warnings

import numpy as np
import pytest

import mckibben as mk
from mckibben.control.registry import controller_names, make_controller
from mckibben.models.friction import friction_names
from mckibben.models.plant import MusclePlant
from mckibben.models.presets import load_preset
from mckibben.sim.batch import simulate_batch
from tests.control.policy_files import registry_params

DEFAULTS = {"integral": {"k_i": 10.0}}
BATCH_LAW = "textile"
"""The law on which every controller's batch run is compared with simulate (the phenomenological sleeve
friction of the paper's Fig. 1; its batch kernels with the integral, PI and SMC laws are compiled by the
comparison's tests too)."""


def _controller(name, directory, **extra):
    return make_controller(name, **{**DEFAULTS.get(name, {}), **registry_params(name, directory), **extra})


CASES = [pytest.param(law, ctl, id=f"{law}-{ctl}") for law in friction_names() for ctl in controller_names()
         if ctl != "policy" or law in (BATCH_LAW, "lugre")]
"""Every law with every controller; the learned policy (whose law knows no plant: its network reads the
position only) with two laws here, the textile law (no internal friction state) and LuGre (one) (it runs on the
viscous law and the twin in tests/control/test_policy.py and on every joint plant in
tests/sim/test_joint_engine.py): each of its pairs compiles a driver of its own, seconds of CI time apiece."""


def _quiet(run):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mk.SimulationWarning)  # "none" has no damping: it may diverge
        return run()


@pytest.mark.parametrize("law, ctl", CASES)
def test_every_law_and_controller_runs(law, ctl, tmp_path):
    plant = MusclePlant.from_ratios(friction=law)
    controller = _controller(ctl, tmp_path)
    res = _quiet(lambda: mk.simulate(plant, controller, 0.07, t_end=3.0))
    friction_states = plant.layouts()[1].names[len(plant.STATE):]  # the law's own (LuGre's bristles)
    assert {"x", "v", "mode", *controller.STATE.names, *friction_states} <= set(res.states)
    assert res.t.size == res.x.size == res.u.size == 3001
    assert res.diverged or np.all((res.u >= 0.0) & (res.u <= 1.0))


@pytest.mark.parametrize("ctl", controller_names())
def test_every_controller_in_the_batch_agrees_with_simulate(ctl, tmp_path):
    plant = MusclePlant.from_ratios(friction=BATCH_LAW)
    controller = _controller(ctl, tmp_path)
    res = _quiet(lambda: mk.simulate(plant, controller, 0.07, t_end=3.0))
    batch = _quiet(lambda: simulate_batch([plant], [controller], 0.07, t_end=3.0))
    assert batch.table["diverged"][0] == float(res.diverged)
    if not res.diverged:
        assert batch.table["final_x_m"][0] == res.x[-1]  # the same compiled kernels
        assert batch.table["stick_slip_transitions"][0] == res.stick_slip_transitions


@pytest.mark.parametrize("ctl", controller_names())
def test_every_controller_drives_the_twin_and_the_batch_agrees(ctl, tmp_path):
    pre = load_preset("rayon")
    plant = pre.plant(2.0)
    controller = (mk.PressureController.from_preset(pre) if ctl == "integral"
                  else _controller(ctl, tmp_path, period=pre.mechanics.period))
    ref = mk.StepSequence((0.0, 2.0), (0.02, 0.05))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mk.SimulationWarning)
        res = mk.simulate(plant, controller, ref, t_end=4.0)
        batch = simulate_batch([plant], [controller], reference=ref, t_end=4.0)
    assert "p" in res.states and res.extras["p_muscle_bar"].shape == res.t.shape
    assert batch.table["final_x_m"][0] == res.x[-1]


def test_a_sampled_integral_through_the_driver_equals_the_same_law_replayed():
    """The one driver calls the controller's compiled law: replaying step() on the recorded samples gives its u."""
    plant = MusclePlant.from_ratios(friction="textile")
    ctl = mk.PIDController(k_p=5.0, k_i=15.0, k_d=0.5, t_f=0.02, period=0.005)
    res = mk.simulate(plant, ctl, 0.07, t_end=2.0)
    state = ctl.init(0.0)
    per = 5
    for k in range(0, 1995, per):
        u, state = ctl.step(state, 0.07, res.x[k], 0.005)
        assert res.u[k + 1] == u
