"""A sweep over the joint: the preset's joint under the integral law, columns in rad, linear verdicts."""

import numpy as np
import pytest

from mckibben.analysis.joint_stability import ki_max_linear
from mckibben.errors import ParameterError
from mckibben.experiments.sweep import SweepSpec, run_sweep
from mckibben.models.joint_presets import load_joint_preset
from mckibben.models.mckibben import BAR


def test_a_joint_sweep_names_angles_and_judges_each_gain_by_the_linearisation(tmp_path):
    spec = SweepSpec(plant="joint", base={"preset": "laas-elbow", "xd": 0.3, "p0": 2.0, "ki": None,
                                          "load-kg": None, "period": None, "pressure": None, "file": None},
                     grids={"ki": [1.0, 40.0]}, t_end=3.0, chunk=10)
    res = run_sweep(spec, tmp_path / "sw", progress=False)
    t = res.table
    assert "final_x_rad" in t and "final_x_m" not in t
    plant = load_joint_preset("laas-elbow").plant(p0_bar=2.0)
    bound = ki_max_linear(plant, 0.3) / BAR  # bar/(rad s)
    for k, stable in zip(t["ki"], t["stable"]):
        assert stable == (1.0 if k < bound else 0.0)
    assert np.isfinite(t["final_x_rad"][0])


def test_a_joint_sweep_refuses_a_muscle_parameter(tmp_path):
    spec = SweepSpec(plant="joint", base={"preset": "laas-elbow", "xd": 0.3}, grids={"xmax": [0.1]})
    with pytest.raises(ParameterError, match="unknown sweep parameter 'xmax' for the joint plant"):
        run_sweep(spec, tmp_path / "sw", progress=False)
