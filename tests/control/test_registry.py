"""The controller registry: names, lazy classes, construction by keywords, CLI options."""

import dataclasses
import importlib

import pytest

import mckibben as mk
from mckibben.control import registry
from mckibben.control.registry import CONTROLLERS, controller_class, controller_names, make_controller


def test_every_name_resolves_to_a_controller_of_that_name():
    assert controller_names() == ("integral", "pi", "pid", "smc", "policy")
    for name in controller_names():
        cls = controller_class(name)
        module, _, attr = CONTROLLERS[name].partition(":")
        assert cls is getattr(importlib.import_module(module), attr)
        assert cls.name == name and issubclass(cls, mk.control.base.Controller)


def test_unknown_name_lists_the_names():
    with pytest.raises(mk.ParameterError, match=r"`name` must be one of 'integral', 'pi', 'pid', 'smc', 'policy'; got 'pdi'"):
        controller_class("pdi")


def test_make_controller_passes_the_fields():
    ctl = make_controller("pid", k_p=3.0, k_d=0.5, period=2e-3)
    assert ctl == mk.control.PIDController(k_p=3.0, k_d=0.5, period=2e-3)
    assert make_controller("integral", k_i=7.0).k_i == 7.0


def test_make_controller_refuses_unknown_and_missing_fields():
    with pytest.raises(mk.ParameterError, match=r"must be among k_p, k_i, k_d, t_f, lag, anti_windup, period; got kp"):
        make_controller("pid", kp=1.0)
    with pytest.raises(mk.ParameterError, match=r"`params` of controller 'integral' must include k_i"):
        make_controller("integral")
    with pytest.raises(mk.ParameterError, match=r"`params` of controller 'policy' must include policy"):
        make_controller("policy")  # its weights file
    with pytest.raises(mk.ParameterError, match=r"`k_s` must be >= 0"):
        make_controller("smc", k_s=-1.0)


@pytest.mark.parametrize("name", [n for n in registry.controller_names() if hasattr(controller_class(n), "OPTIONS")])
def test_options_name_fields_with_units(name):
    cls = controller_class(name)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    targets = [field for field, _ in cls.OPTIONS.values()]
    assert len(set(targets)) == len(targets) and set(targets) == set(fields)  # every field once, nothing else
    for flag, (field, help_text) in cls.OPTIONS.items():
        assert flag.replace("-", "").isalnum() and flag == flag.lower()
        if fields[field].type not in ("bool",):
            assert "," in help_text, f"{flag}: the help must end with the unit"
