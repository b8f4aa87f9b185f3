"""Register maps and rig URLs: every number checked, every bad one named."""

import dataclasses
import math

import pytest

from mckibben.errors import ParameterError
from mckibben.rig import RegisterMap, load_register_map, parse_rig_url
from mckibben.rig.regmap import WD_MAX_MS


def test_preset_map_has_the_lease_and_a_bounded_watchdog():
    m = load_register_map(None)
    assert m.lease_claim_address == 19 and m.lease_status_address == 20
    assert 0 < m.wd_timeout_ms <= WD_MAX_MS
    # The pressure scale inverts within one raw count.
    assert m.pressure_for_raw(m.raw_for_pressure(2.5)) == pytest.approx(2.5, abs=m.p_max_bar / m.ao_raw_full_scale)


@pytest.mark.parametrize("field, value, match", [
    ("timeout_s", math.nan, "`timeout_s` must be a finite"),
    ("timeout_s", -0.1, r"`timeout_s` must lie in \(0, 10\] s"),
    ("timeout_s", math.inf, "`timeout_s` must be a finite"),
    ("p_max_bar", -5.0, "`p_max_bar` must be > 0 bar"),
    ("ao_mA_full_scale", math.nan, "`ao_mA_full_scale` must be a finite"),
    ("i_min_mA", math.inf, "`i_min_mA` must be a finite"),
    ("pulley_radius_m", 0.0, "`pulley_radius_m` must be > 0 m"),
    ("port", 0, r"`port` must be a whole number in \[1, 65535\]"),
    ("port", 502.0, "`port` must be a whole number"),
    ("ao_address", -1, "`ao_address` must be a whole number"),
    ("pressure_address", 70000, "`pressure_address` must be a whole number"),
    ("counts_per_rev", 0, "`counts_per_rev` must be a whole number"),
    ("wd_timeout_ms", 0, r"`wd_timeout_ms` must be a whole number in \[1, 1000\]"),
    ("wd_timeout_ms", WD_MAX_MS + 1, r"in \[1, 1000\]"),
    ("stroke_m", (0.0, math.nan), "`stroke_m` must be a pair"),
    ("stroke_m", (0.1, 0.05), "`stroke_m` must be a pair"),
    ("host", "", "`host` must be a host name"),
])
def test_bad_map_values_are_refused(field, value, match):
    with pytest.raises(ParameterError, match=match):
        dataclasses.replace(RegisterMap(), **{field: value})


def test_map_file_names_the_file_and_the_key(tmp_path):
    p = tmp_path / "rig.toml"
    p.write_text("[modbus]\ntimeout_s = nan\n")
    with pytest.raises(ParameterError, match=r"rig\.toml: `timeout_s` must be a finite"):
        load_register_map(p)
    p.write_text("[watchdog]\ntimeout_ms = -5\n")
    with pytest.raises(ParameterError, match="`wd_timeout_ms` must be a whole number"):
        load_register_map(p)


@pytest.mark.parametrize("url", ["modbus://127.0.0.1:99999", "modbus://[::1", "modbus://127.0.0.1",
                                 "modbus://:502", "modbus://127.0.0.1:0"])
def test_bad_urls_are_refused(url):
    with pytest.raises(ParameterError, match="must look like modbus://HOST:PORT"):
        parse_rig_url(url)


def test_ipv6_url():
    m = parse_rig_url("modbus://[::1]:5020")
    assert (m.host, m.port) == ("::1", 5020)
