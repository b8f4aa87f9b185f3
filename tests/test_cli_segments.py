"""`simulate --json` reports one object per step segment beside their summary."""

import json

import pytest

from mckibben.cli import main

SEGMENT_KEYS = {"index", "t_start_s", "t_end_s", "x_from_m", "x_to_m", "step_m", "overshoot_m", "overshoot_pct",
                "rebound_m", "t95_s", "steady_state_error_m", "settled", "saturated", "limit_contact",
                "stick_slip_transitions", "diverged"}


def _run(capsys, *argv):
    assert main(["simulate", "--friction", "viscous", "--ki", "10", "--json", *argv]) == 0
    return json.loads(capsys.readouterr().out)


def test_multi_level_run_gets_one_segment_per_level(capsys):
    out = _run(capsys, "--reference", "steps:0=0.02,8=0.09,20=0.02", "--t-end", "30")
    segs = out["segments"]
    assert [s["t_start_s"] for s in segs] == [0.0, 8.0, 20.0]
    assert all(set(s) == SEGMENT_KEYS for s in segs)
    assert [s["x_from_m"] for s in segs[1:]] == [0.02, 0.09]
    for s in segs:
        # Each overshoot is relative to its own step: bounded by the travel to the stop, never 350 %.
        travel = s["x_to_m"] if s["step_m"] < 0 else 0.1 - s["x_to_m"]
        assert 0.0 <= s["overshoot_pct"] <= travel / abs(s["step_m"]) * 100 + 1e-9
        assert s["overshoot_m"] == pytest.approx(s["overshoot_pct"] / 100 * abs(s["step_m"]))
    summ = out["segment_summary"]
    worst = max(segs, key=lambda s: s["overshoot_pct"])
    assert summ["worst_overshoot_pct"] == worst["overshoot_pct"] and summ["worst_overshoot_segment"] == worst["index"]
    assert summ["slowest_t95_s"] == max(s["t95_s"] for s in segs)
    # Top level: the last step, from its own change at 20 s.
    assert out["step_segment"] == 2 and out["overshoot_pct"] == segs[2]["overshoot_pct"]
    assert out["t95_s"] == segs[2]["t95_s"]


def test_single_step_top_level_equals_segment_0(capsys):
    out = _run(capsys)
    assert len(out["segments"]) == 1 and out["step_segment"] == 0
    assert out["t95_s"] == out["segments"][0]["t95_s"] and out["overshoot_pct"] == out["segments"][0]["overshoot_pct"]


def test_sinusoid_has_no_segments_and_says_so(capsys):
    out = _run(capsys, "--reference", "sine:0.05:0.02:0.2", "--t-end", "10")
    assert out["segments"] == [] and out["overshoot_pct"] is None and out["t95_s"] is None
    assert "no step segments" in out["segment_summary"]["note"]


def test_text_output_lists_segments(capsys):
    assert main(["simulate", "--friction", "viscous", "--ki", "10", "--reference", "step:0.02:0.06:3",
                 "--t-end", "8"]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("segment ")]
    assert len(lines) == 2 and "index=1" in lines[1] and "t_start_s=3" in lines[1]
