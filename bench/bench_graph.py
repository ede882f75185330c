"""Benchmark of the whole graph (issue 3): every node its own process over Fast DDS.

Prints, for the default mission (baseline fins, both tracking resonance):
* lockstep (--real-time-factor 0) at the default tick (config/fin_sim.yaml, 0.1 s): simulated
  seconds per wall second over a 60 s mission (goal >= 10x on this 2-core machine);
* the same mission with shorter ticks (``--ticks``, default 0.05 and 0.01 s), to show what the
  tick costs in wall time and what it changes in the results (lock frequency, flap amplitude,
  mean thrust, final speed): the physics (1 ms) and the fin's samples (10 ms) do not change with
  the tick, only how often the nodes exchange waveforms, wrenches and odometry;
* real time (--real-time-factor 1): the real-time factor achieved, step overruns and the p50/p99
  lateness of the control loop (wall time from a tick's due time until every node has finished it).

Usage: python bench/bench_graph.py [--duration 60] [--rt-duration 20] [--ticks 0.05,0.01]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import subprocess
import sys


def run(*args: str) -> dict:
    cmd = [sys.executable, "-c",
           "import sys; from ipmc_fin_ros.cli.fin_sim import main; sys.exit(main())",
           "--json", "--quiet", *args]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def line(label: str, s: dict) -> str:
    f = s["fins"]["left"]
    return (f"  {label:>12}: x{s['real_time_factor']:6.2f} real time ({s['wall_time_s']:5.1f} s "
            f"wall); lock {f['resonance_hz']:.3f} Hz at t={f['locked_at_s']:.1f} s, flap "
            f"{math.degrees(f['flapping_amplitude_rad']):.3f} deg, mean thrust "
            f"{f['mean_thrust_n'] * 1e6:.3f} uN, final speed "
            f"{s['vehicle']['final_speed_m_s'] * 1e3:.3f} mm/s")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--rt-duration", type=float, default=20.0,
                    help="simulated seconds of the real-time run (0: skip it)")
    ap.add_argument("--ticks", default="0.05,0.01",
                    help="shorter ticks to compare [s], comma-separated ('' for none)")
    a = ap.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(1, 200)))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    ls = run("--duration", str(a.duration), "--real-time-factor", "0")
    print(f"lockstep, default tick: {ls['sim_time_s']:.1f} s simulated in "
          f"{ls['wall_time_s']:.1f} s wall = x{ls['real_time_factor']:.2f} real time (goal x10: "
          f"ratio {ls['real_time_factor'] / 10:.2f}); tick completion p50 "
          f"{ls['clock']['lateness_p50_ms']:.2f} ms, p99 {ls['clock']['lateness_p99_ms']:.2f} ms")
    print(f"  physics core: resonance {ls['predicted']['resonance_hz']:.3f} Hz")
    print(line("default", ls))
    for tick in [float(t) for t in a.ticks.split(",") if t.strip()]:
        print(line(f"tick {tick:g} s", run("--duration", str(a.duration), "--real-time-factor",
                                           "0", "--step", str(tick))))
    if a.rt_duration <= 0:
        return 0
    rt = run("--duration", str(a.rt_duration), "--real-time-factor", "1")
    ticks = rt["clock"].get("ticks", float("nan"))
    ticks = f"{ticks:.0f}" if math.isfinite(ticks) else "?"
    print(f"real time x1: achieved x{rt['real_time_factor']:.3f}, step overruns "
          f"{rt['clock']['step_overruns']:.0f} of {ticks} ticks, control-loop "
          f"lateness p50 {rt['clock']['lateness_p50_ms']:.2f} ms, p99 "
          f"{rt['clock']['lateness_p99_ms']:.2f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
