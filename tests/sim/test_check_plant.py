"""check_plant: every shipped plant passes it; deliberately broken plants fail it, each for its own reason."""

import dataclasses

import numpy as np
import pytest

from mckibben.errors import ProtocolError
from mckibben.models.friction import friction_names
from mckibben.models.plant import MusclePlant
from mckibben.models.presets import load_preset
from mckibben.sim.check import check_plant
from tests.joint_plants import every_joint_plant

PLANTS = [pytest.param(MusclePlant.from_ratios(friction=law), id=f"muscle-{law}")
          for law in friction_names()]
PLANTS += [pytest.param(load_preset(name).plant(2.0), id=f"twin-{name}") for name in ("rayon", "plastic", "metal")]
PLANTS += [pytest.param(plant, id=name) for name, plant in every_joint_plant()]


@pytest.mark.parametrize("plant", PLANTS)
def test_every_shipped_plant_passes(plant):
    check_plant(plant)


@dataclasses.dataclass(frozen=True)
class _Edited(MusclePlant):
    """A muscle plant whose packed parameters are edited by name (to break one property)."""

    edits: tuple = ()

    def pack(self):
        p = super().pack()
        layout = self.layouts()[0]
        for name, value in self.edits:
            p[layout.index(name)] = value
        return p


def _edited(friction, **edits):
    base = MusclePlant.from_ratios(friction=friction)
    return _Edited(base.muscle, base.load, base.damping, edits=tuple(edits.items()))


def test_a_plant_that_lifts_off_with_no_drive_fails():
    with pytest.raises(ProtocolError, match="stay at rest"):
        check_plant(_edited("viscous", r_m=-0.1))  # a load pulling upward


def test_a_friction_that_injects_energy_fails():
    with pytest.raises(ProtocolError, match="dissipate"):
        check_plant(_edited("viscous", friction_c_v=-0.5))  # negative damping: the swing grows


def test_a_layout_that_does_not_fit_fails():
    class Short(MusclePlant):
        def pack(self):
            return super().pack()[:-1]

    base = MusclePlant.from_ratios()
    with pytest.raises(ProtocolError, match="sizes"):
        check_plant(Short(base.muscle, base.load, base.damping))


def test_not_a_plant_fails():
    with pytest.raises(ProtocolError, match="Plant"):
        check_plant(object())


def test_non_finite_parameters_fail():
    with pytest.raises(ProtocolError, match="finite"):
        check_plant(_edited("viscous", gain=np.nan))
