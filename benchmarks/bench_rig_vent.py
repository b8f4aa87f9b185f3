"""How fast the simulated rig vents when its controller dies, and how much of the run log is lost.

Starts ``mckibben rig serve-sim`` (rayon, 5 kg), runs ``mckibben run`` against it at 100 Hz on
a 2 -> 9 cm step, and once the muscle is pressurised either kills the controller (SIGKILL: the
server sees the connection drop) or freezes it (SIGSTOP: the connection stays open and only the
watchdog can vent). A side connection polls the server (one Modbus read, about every 2 ms) for
the time until the output reads 0 and until the muscle pressure is below 0.05 bar; the log
loss is the wall-clock time from the kill back to the last row on disk.

Run: python benchmarks/bench_rig_vent.py [--trials N]
"""

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time

from mckibben.rig import ModbusRig, read_log
from simrig import serve_sim


def _trial(regmap, sig, logdir):
    url = f"modbus://{regmap.host}:{regmap.port}"
    ctl = subprocess.Popen([sys.executable, "-m", "mckibben.cli", "run", "--rig", url, "--reference",
                            "step:0.02:0.09:1", "--duration", "30", "--log", logdir, "--quiet"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    side = ModbusRig(regmap, configure_watchdog=False).open()
    try:
        t0 = time.monotonic()
        while side.read().command_bar <= 0.5:
            if time.monotonic() - t0 > 30 or ctl.poll() is not None:
                raise SystemExit("the controller never pressurised the rig")
            time.sleep(0.02)
        time.sleep(0.5)
        t_wall, t_kill = time.time(), time.monotonic()
        os.kill(ctl.pid, sig)
        vent = low = None
        while low is None and time.monotonic() - t_kill < 5.0:
            r = side.read()
            now = time.monotonic() - t_kill
            if vent is None and r.command_bar == 0.0:
                vent = now
            if vent is not None and r.pressure_bar < 0.05:
                low = now
            time.sleep(0.002)
    finally:
        side.close()
        if ctl.poll() is None:
            ctl.kill()
        ctl.wait(5)
    loss = t_wall - float(read_log(logdir).columns["unix_s"][-1])
    return vent, low, loss


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=3, help="trials per signal (3)")
    args = ap.parse_args()
    proc, regmap = serve_sim()
    try:
        print(f"watchdog timeout {regmap.wd_timeout_ms} ms")
        print(f"{'signal':8s} {'output 0 after':>15s} {'p < 0.05 bar after':>19s} {'log loss':>9s}")
        for sig in (signal.SIGKILL, signal.SIGSTOP):
            for _ in range(args.trials):
                with tempfile.TemporaryDirectory() as d:
                    vent, low, loss = _trial(regmap, sig, d)
                fmt = lambda v: "never" if v is None else f"{v * 1e3:.0f} ms"  # noqa: E731
                print(f"{sig.name:8s} {fmt(vent):>15s} {fmt(low):>19s} {loss * 1e3:7.0f} ms")
    finally:
        proc.terminate()
        proc.wait(5)


if __name__ == "__main__":
    main()
