"""Bad input to the joint is refused with a ParameterError naming the argument (no traceback, no silent result)."""

import warnings

import pytest

from mckibben.analysis.joint_stability import stability_map
from mckibben.cli import main
from mckibben.control.cocontraction import CoContraction
from mckibben.control.registry import make_controller
from mckibben.errors import ParameterError, SimulationWarning
from mckibben.models.joint_plant import JointPlant
from mckibben.models.mckibben import BAR
from mckibben.sim.engine import simulate
from tests.joint_plants import joint_plant, laas_joint


@pytest.mark.parametrize("kw, match", [
    (dict(stops=(1.0,)), "`stops` must be \\(theta_min, theta_max\\)"),
    (dict(pre_contraction=0.0), "`pre_contraction` must lie in \\(0"),
])
def test_the_joint_refuses_bad_geometry(kw, match):
    with pytest.raises(ParameterError, match=match):
        laas_joint(**kw) if "stops" in kw else _joint_with(**kw)


def _joint_with(**kw):
    import dataclasses

    return dataclasses.replace(laas_joint(), **kw)


@pytest.mark.parametrize("schedule, match", [
    (((0.0, 1e5), (1.0,)), "`schedule\\[1\\]` must be a \\(t_s, p0_Pa\\) pair"),
    (((0.0, "x"),), "`schedule\\[0\\]` must be a \\(t_s, p0_Pa\\) pair"),
    (5, "`schedule` must be a sequence"),
])
def test_a_bad_p0_schedule_is_refused_by_the_plant_and_the_mapping(schedule, match):
    with pytest.raises(ParameterError, match=match):
        JointPlant(laas_joint(), p0=2 * BAR, schedule=schedule)
    with pytest.raises(ParameterError, match=match):
        CoContraction(p0=2 * BAR, p_max=5 * BAR, schedule=schedule)


@pytest.mark.parametrize("theta", [5.0, float("nan")])
def test_an_angle_outside_the_range_is_refused(theta):
    plant = joint_plant("textile")
    with pytest.raises(ParameterError, match="`x0`"):
        plant.equilibrium_start(theta)
    with pytest.raises(ParameterError):
        stability_map(plant, [2.0 * BAR], [0.0], theta)


def test_a_controller_that_cannot_hold_the_start_says_so():
    """A PD law (no integral) has no state that holds the equilibrium command: the run starts empty, warned."""
    plant = joint_plant()  # the textile law: its PID driver is the comparison study's (compiled once)
    pd = make_controller("pid", k_p=1.0, k_i=0.0, k_d=0.1, period=1e-3)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = simulate(plant, pd, 0.3, t_end=0.5)
    assert any(issubclass(w.category, SimulationWarning) and "cannot hold the start" in str(w.message)
               for w in caught)
    assert res.u[0] == 0.0


@pytest.mark.parametrize("argv, message", [
    (["simulate", "--plant", "joint", "--ki", "-1", "--t-end", "1"], "`--ki` must be > 0 bar/(rad s)"),
    (["stability", "--plant", "joint", "--ki", "0"], "`--ki` must be > 0 bar/(rad s)"),
])
def test_the_cli_names_the_flag(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err
