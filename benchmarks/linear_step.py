"""Cost of the linear tier's env step and of the piston's command, the parts of a linear-tier
control interval that are not the policy's.

    PYTHONPATH=. python benchmarks/linear_step.py [--repeat 5]

Prints the median over the repeats of: ControlledMotion.command (one 0.1 s interval, 50 fine
sub-steps) and command + LinearTank.advance for the Kobe-depth tank with three probes.
Timings depend on the machine and its load: compare rows of one sitting only.
"""
from __future__ import annotations

import argparse
import math
import statistics
import time

from wavegym.models.linear import LinearTank
from wavegym.motion import ControlledMotion
from wavegym.probes import Probe


def command_cost(n: int = 500) -> float:
    c = ControlledMotion(0.5, 2.0, dt_fine=0.002)
    t0 = time.perf_counter()
    for k in range(n):
        c.command(0.05 * math.sin(0.3 * k), 0.1 * k, 0.1 * (k + 1))
    return (time.perf_counter() - t0) / n


def env_step_cost(n: int = 300, x: float = 24.6) -> float:
    c = ControlledMotion(vmax=0.5, amax=2.0)
    probes = [Probe("g1", "elevation", 10.0), Probe("g2", "elevation", x), Probe("p", "pressure", x, 0.0)]
    tank = LinearTank(probes, 1.1, output_dt=0.02, motion=c)
    t0 = time.perf_counter()
    for k in range(n):
        c.command(0.03 * math.sin(0.2 * k), 0.1 * k, 0.1 * (k + 1))
        tank.advance(0.1 * (k + 1))
    return (time.perf_counter() - t0) / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    rows = {"ControlledMotion.command per 0.1 s": command_cost, "linear env step (command + advance)": env_step_cost}
    print("| what | median (ms) | min (ms) |\n|---|---|---|")
    for name, f in rows.items():
        ts = [f() for _ in range(args.repeat)]
        print(f"| {name} | {1e3 * statistics.median(ts):.3f} | {1e3 * min(ts):.3f} |")


if __name__ == "__main__":
    main()
