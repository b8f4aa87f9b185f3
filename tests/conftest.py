import os
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

POLICY = Path(__file__).resolve().parents[1] / "examples" / "optional" / "muscle_lift_policy.npz"
"""The learned policy shipped with the examples (a contender of the quick comparison study)."""


@pytest.fixture(scope="session")
def quick_study():
    """The comparison's quick study (its plants, tasks and budget) with the learned policy and the 100 ms
    period, computed once: tests/experiments/test_compare.py checks it, tests/test_cli.py's reproduce renders
    it in its report (a second quick study there cost the suite tens of seconds, mostly batch kernels)."""
    from mckibben.experiments import compare

    return compare.run_study(quick=True, contenders=("integral", "pi", "policy"), policy=POLICY,
                             conditions=("nominal", "delay_20ms", "period_100ms"))
