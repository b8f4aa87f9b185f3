"""Specialised kernels are named by their template, their bindings and the source of what they import: a
changed dependency (an edited layout, an upgrade) gives a new generated file, never a stale compiled kernel."""

from mckibben.sim import _specialise as sp

_BINDINGS = {"friction_force": "mckibben.models.friction.textile:force",
             "friction_static": "mckibben.models.friction.textile:static_ratio",
             "friction_state_rate": "mckibben.models.friction.textile:state_rate",
             "FRICTION_STICTION": "mckibben.models.friction.textile:STICTION",
             "FRICTION_NSTATE": "mckibben.models.friction.textile:NSTATE"}


def _render():
    return sp._render(sp._template_source("mckibben.sim._joint"), _BINDINGS, "mckibben.sim._joint")


def test_the_generated_source_changes_when_a_transitive_dependency_does(monkeypatch):
    before = _render()
    assert before == _render()  # deterministic
    # joint_plant holds the layout whose indices the kernel compiles in; layout.py is two imports away
    for name in ("mckibben.models.joint_plant", "mckibben.layout"):
        text = sp._module_source(name)
        assert text is not None
        monkeypatch.setitem(sp._SOURCES, name, text + "\n# edited\n")
        assert _render() != before, name
        monkeypatch.setitem(sp._SOURCES, name, text)
    assert _render() == before


def test_a_module_outside_the_package_does_not_enter_the_digest():
    deps = sp._imported("import numpy as np\nfrom numba import njit\nfrom mckibben.sim.counters import SLIP\n",
                        "mckibben.sim", True)
    assert deps == {"mckibben.sim.counters", "mckibben.sim.counters.SLIP"}
    assert sp._module_source("mckibben.sim.counters.SLIP") is None  # a name, not a module: skipped
