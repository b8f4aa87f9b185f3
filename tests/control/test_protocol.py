"""check_controller: every registered controller passes; deliberately broken ones fail, each for its reason."""

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest
from numba import njit

import mckibben as mk
from mckibben.control import check_controller, controller_names, make_controller
from mckibben.control.base import Controller
from mckibben.errors import ProtocolError
from mckibben.layout import Layout
from tests.control.policy_files import registry_params

DEFAULTS = {"integral": {"k_i": 10.0}}  # the integral's gain has no default
VARIANTS = [
    mk.IntegralController(k_i=10.0, period=1e-3),
    mk.IntegralController(k_i=10.0, anti_windup=True, period=1e-3),
    mk.IntegralController(k_i=10.0, lag=0.0, anti_windup=True),
    mk.IntegralController(k_i=10.0, lag_on="reference", period=1e-3),
    mk.control.PIDController(anti_windup=True, lag=0.0, t_f=0.0),
    mk.control.PIController(k_p=0.0, anti_windup=True),
    mk.control.SlidingModeController(anti_windup=True, k_i=0.0, lag=0.0),
]


@pytest.mark.parametrize("name", controller_names())
def test_every_registered_controller_passes(name, tmp_path):
    ctl = make_controller(name, **DEFAULTS.get(name, {}), **registry_params(name, tmp_path))  # policy: a file
    assert type(ctl).name == name
    assert check_controller(ctl, seed=3) is None


@pytest.mark.parametrize("ctl", VARIANTS, ids=repr)
def test_every_shipped_variant_passes(ctl):
    assert check_controller(ctl, seed=3) is None


# -- broken controllers --------------------------------------------------------------------------------------
PARAMS = Layout("k", units=("1/m",))
STATE = Layout("z", units=("m s",))
(K,) = PARAMS.indices
(Z,) = STATE.indices


@njit(error_model="numpy")
def good_law(cp, cs, x_ref, x, dt):
    if not (math.isfinite(x_ref) and math.isfinite(x)):
        return 0.0
    cs[Z] += dt * (x_ref - x)
    return min(max(cp[K] * cs[Z], 0.0), 1.0)


@njit(error_model="numpy")
def unclipped_law(cp, cs, x_ref, x, dt):
    if not (math.isfinite(x_ref) and math.isfinite(x)):
        return 0.0
    cs[Z] += dt * (x_ref - x)
    return cp[K] * cs[Z]


@njit(error_model="numpy")
def nan_blind_law(cp, cs, x_ref, x, dt):
    cs[Z] += dt * (x_ref - x)
    u = cp[K] * cs[Z]
    return min(max(u, 0.0), 1.0)  # NaN falls through the clip, and winds the state


def python_law(cp, cs, x_ref, x, dt):
    return good_law(cp, cs, x_ref, x, dt)


@dataclass(frozen=True)
class Toy(Controller):
    """A minimal integral law, correct unless a subclass breaks it."""

    k: float = 5.0
    period: float | None = 1e-3

    name: ClassVar[str] = "toy"
    PARAMS: ClassVar[Layout] = PARAMS
    STATE: ClassVar[Layout] = STATE
    LAW: ClassVar[str] = f"{__name__}:good_law"

    def __post_init__(self):
        object.__setattr__(self, "k", mk._validate.validate_positive("k", self.k, "1/m"))
        if self.period is not None:
            object.__setattr__(self, "period", mk._validate.validate_positive("period", self.period, "s"))

    def pack(self):
        return PARAMS.pack(k=self.k)

    def initial_state(self, x0=0.0):
        return STATE.pack(z=0.0)


@dataclass(frozen=True)
class StepDiffers(Toy):
    def step(self, state, x_ref, x, dt):
        u, st = super().step(state, x_ref, x, dt)
        return u, st._replace(z=st.z * 0.5)  # the law's state is not what step returns


@dataclass(frozen=True)
class MutatesInput(Toy):
    def step(self, state, x_ref, x, dt):
        if isinstance(state, np.ndarray):
            u = self.law(self.pack(), state, x_ref, x, dt)  # works on the caller's array
            return u, self.state_type()(*state)
        return super().step(state, x_ref, x, dt)


@dataclass(frozen=True)
class OutOfRange(Toy):
    LAW: ClassVar[str] = f"{__name__}:unclipped_law"


@dataclass(frozen=True)
class NanBlind(Toy):
    LAW: ClassVar[str] = f"{__name__}:nan_blind_law"


@dataclass(frozen=True)
class NotCompiled(Toy):
    LAW: ClassVar[str] = f"{__name__}:python_law"


@dataclass(frozen=True)
class Unvalidated(Toy):
    offset: float = 0.0  # never checked

    def __post_init__(self):
        super().__post_init__()


@dataclass(frozen=True)
class WrongShape(Toy):
    def pack(self):
        return np.array([self.k, 0.0])


@dataclass
class NotFrozen(Controller):
    period: float | None = 1e-3


@dataclass(frozen=True)
class SampledOnlyWithoutPeriod(Toy):
    period: float | None = None


@pytest.mark.parametrize(
    "ctl, match",
    [
        (StepDiffers(), r"StepDiffers: step\(\) differs from the compiled law"),
        (MutatesInput(), r"step\(\) changed the state array it was given"),
        (OutOfRange(), r"command .* outside output_range \(0.0, 1.0\)"),
        (NanBlind(), r"law given \(x_ref, x, dt\) = \(nan, 0.05, 0.001\) must return 0.0 and keep the state"),
        (NotCompiled(), r"`LAW` = '.*:python_law' must be a numba-compiled function; got function"),
        (Unvalidated(), r"`offset` = NaN was accepted: the parameter is not validated"),
        (WrongShape(), r"pack\(\) must be a float64 array of shape \(1,\); got float64 \(2,\)"),
        (NotFrozen(), r"must be a frozen dataclass"),
        (SampledOnlyWithoutPeriod(), r"`period` is None but the law is not continuous"),
    ],
    ids=lambda v: type(v).__name__ if isinstance(v, Controller) else "",
)
def test_broken_controllers_fail(ctl, match):
    with pytest.raises(ProtocolError, match=match):
        check_controller(ctl)


def test_the_toy_itself_passes_and_the_error_is_an_assertion():
    check_controller(Toy())
    assert issubclass(ProtocolError, AssertionError) and issubclass(ProtocolError, mk.errors.MckibbenError)


def test_not_a_controller():
    @dataclass(frozen=True)
    class Plain:
        k: float = 1.0

    with pytest.raises(ProtocolError, match=r"Plain: must mix in mckibben.control.base.Controller"):
        check_controller(Plain())
    with pytest.raises(ProtocolError, match=r"must be a dataclass instance"):
        check_controller(object())

    @dataclass(frozen=True)
    class NoLaw(Toy):
        LAW: ClassVar[str] = "mckibben.nowhere:law"

    with pytest.raises(ProtocolError, match=r"`LAW` = 'mckibben.nowhere:law' does not load: No module named"):
        check_controller(NoLaw())
