"""Start ``mckibben rig serve-sim`` for the rig benchmarks (a helper, not a benchmark itself)."""

import dataclasses
import subprocess
import sys

from mckibben.rig import RegisterMap, load_register_map


def serve_sim(*, load_kg: float = 5.0) -> tuple[subprocess.Popen, RegisterMap]:
    """The simulated rig (rayon, ``load_kg`` kg) in a child process, and the register map that reaches it.

    The caller terminates the process.
    """
    proc = subprocess.Popen([sys.executable, "-m", "mckibben.cli", "rig", "serve-sim", "--load-kg", f"{load_kg:g}"],
                            stdout=subprocess.PIPE, text=True)
    host, port = proc.stdout.readline().strip().rsplit(" ", 1)[1].rsplit(":", 1)
    return proc, dataclasses.replace(load_register_map(None), host=host, port=int(port))
