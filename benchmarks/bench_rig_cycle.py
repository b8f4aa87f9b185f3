"""Cost of one control cycle's Modbus traffic (read block, output write, watchdog feed) on loopback.

Starts ``mckibben rig serve-sim`` and times 1400 cycles of read() + write() + feed() through
:class:`~mckibben.rig.ModbusRig` (after 100 warm-up cycles), 2 ms apart; prints median and p90.

Run: python benchmarks/bench_rig_cycle.py
"""

import statistics
import time

from mckibben.rig import ModbusRig
from simrig import serve_sim


def main() -> None:
    proc, regmap = serve_sim()
    try:
        with ModbusRig(regmap) as rig:
            ts = []
            for _ in range(1500):
                t0 = time.perf_counter()
                rig.read()
                rig.write(1.0)
                rig.feed()
                ts.append(time.perf_counter() - t0)
                time.sleep(0.002)
        ts = sorted(ts[100:])
        print(f"read + write + feed over loopback: median {statistics.median(ts) * 1e6:.0f} us, "
              f"p90 {ts[int(0.9 * len(ts))] * 1e6:.0f} us")
    finally:
        proc.terminate()
        proc.wait(5)


if __name__ == "__main__":
    main()
