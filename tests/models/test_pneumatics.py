"""I/P converter, ISO 6358 orifice and chamber."""

import numpy as np
import pytest

import mckibben as mk
from mckibben.models.mckibben import BAR
from mckibben.models.pneumatics import RHO_ANR, IPConverter, Orifice, PneumaticChain


def test_converter_mapping():
    c = IPConverter()
    assert c.pressure_for_current(2.0) == 0.0
    assert c.pressure_for_current(20.0) == pytest.approx(5 * BAR)
    assert c.pressure_for_current(11.0) == pytest.approx(2.5 * BAR)
    assert c.pressure_for_current(0.0) == 0.0  # single effect: below 2 mA nothing is pushed
    assert c.pressure_for_current(25.0) == pytest.approx(5 * BAR)
    np.testing.assert_allclose(c.current_for_pressure(c.pressure_for_current([4.0, 12.5])), [4.0, 12.5])
    with pytest.raises(mk.ParameterError, match="`i_max_mA` must be > i_min_mA = 2 mA; got 1"):
        IPConverter(i_max_mA=1.0)


def test_orifice_flow_function():
    o = Orifice(critical_ratio=0.3)
    assert o.flow_function(0.1) == 1.0 and o.flow_function(0.3) == 1.0
    assert o.flow_function(1.0) == 0.0
    r = np.linspace(0.0, 1.0, 20001)
    phi = o.flow_function(r)
    assert np.all(np.diff(phi) <= 1e-15)  # non-increasing
    assert np.max(np.abs(np.diff(phi))) < 0.01  # continuous, also at b and at the laminar ratio
    # Subsonic ISO 6358 formula between b and the laminar ratio.
    assert o.flow_function(0.65) == pytest.approx(np.sqrt(1 - ((0.65 - 0.3) / 0.7) ** 2))


def test_mass_flow_choked_and_reversed():
    o = Orifice(sonic_conductance=1e-9, critical_ratio=0.3)
    q = o.mass_flow(6e5, 1e5)
    assert q == pytest.approx(1e-9 * RHO_ANR * 6e5)
    assert o.mass_flow(1e5, 6e5) == pytest.approx(-q)
    assert o.mass_flow(2e5, 2e5) == 0.0


def test_chamber_rate_signs():
    ch = PneumaticChain()
    v = 1e-4
    assert ch.pressure_rate(1 * BAR, 3 * BAR, v, 0.0) > 0  # filling
    assert ch.pressure_rate(3 * BAR, 0.0, v, 0.0) < 0  # exhausting
    # Expanding at equal pressures lowers the pressure (polytropic), shrinking raises it.
    assert ch.pressure_rate(2 * BAR, 2 * BAR, v, 1e-5) < 0 < ch.pressure_rate(2 * BAR, 2 * BAR, v, -1e-5)


def test_chain_validation():
    with pytest.raises(mk.ParameterError, match=r"`polytropic_index` must lie in \[1, 1.4\]; got 1.6"):
        PneumaticChain(polytropic_index=1.6)
    with pytest.raises(mk.ParameterError, match="`converter` must be an IPConverter"):
        PneumaticChain(converter="samson")
