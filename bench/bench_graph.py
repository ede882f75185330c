"""Benchmark of the whole graph: in-process, composed and separate processes, side by side.

Prints, for the default mission (baseline fins, both tracking resonance), each run's real-time
factor (simulated seconds per wall second of the stepping, first tick to last), the wall time of
the whole command (start-up and summary included) and the figures it produced (lock, flap,
thrust, speed, digest):

* ``--in-process`` (the cores stepped in one process, no DDS; goal >= x200 real time on one core,
  and the whole command >= 10x faster than the DDS lockstep run of a ``--long`` mission);
* lockstep over DDS, every node its own process (goal >= x10 at the default 0.1 s tick);
* lockstep over DDS, each vehicle's nodes in one process (``--composed``);
* both DDS modes at shorter ticks (``--ticks``; goal x10 at 0.01 s for the faster mode), with
  the ratio composed / processes at each tick and the in-process factor at that tick (the
  cores' own cost, which bounds what any DDS mode can reach);
* real time (``--real-time-factor 1``): the factor achieved, step overruns and the p50/p99
  lateness of the control loop.

The digests of the in-process and the DDS lockstep runs at the same tick must be equal.
Figures vary by a factor 2-3 with other load on the machine (the load average is printed).

Usage: python bench/bench_graph.py [--duration 60] [--long 300] [--rt-duration 20]
                                   [--ticks 0.01] [--skip-dds]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import subprocess
import sys
import time


def run(*args: str) -> tuple[dict, float]:
    cmd = [sys.executable, "-c",
           "import sys; from ipmc_fin_ros.cli.fin_sim import main; sys.exit(main())",
           "--json", "--quiet", *args]
    t0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1]), time.perf_counter() - t0


def fmt(v: float | None, spec: str = ".3f", scale: float = 1.0) -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{v * scale:{spec}}"


def line(label: str, s: dict, cmd_wall: float) -> str:
    f = s["fins"]["left"]
    return (f"  {label:>26}: x{fmt(s['real_time_factor'], '7.2f')} real time "
            f"({fmt(s['wall_time_s'], '5.2f')} s stepping, {cmd_wall:5.2f} s command); lock "
            f"{fmt(f.get('resonance_hz'))} Hz at t={fmt(f.get('locked_at_s'), '.1f')} s, flap "
            f"{fmt(f.get('flapping_amplitude_rad'), '.3f', 180 / math.pi)} deg, thrust "
            f"{fmt(f.get('mean_thrust_n'), '.3f', 1e6)} uN, speed "
            f"{fmt(s['vehicle'].get('final_speed_m_s'), '.3f', 1e3)} mm/s, digest "
            f"{s['digest'][:12]}")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--long", type=float, default=300.0,
                    help="mission for the whole-command comparison [s] (0: skip)")
    ap.add_argument("--rt-duration", type=float, default=20.0,
                    help="simulated seconds of the real-time run (0: skip it)")
    ap.add_argument("--ticks", default="0.01",
                    help="shorter ticks to compare [s], comma-separated ('' for none)")
    ap.add_argument("--skip-dds", action="store_true", help="in-process only")
    a = ap.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(1, 200)))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    print(f"load average at start: {os.getloadavg()[0]:.2f} (2 cores)")
    d = str(a.duration)
    ip, ip_wall = run("--duration", d, "--in-process")
    print(f"default mission, {a.duration:g} s (physics core: resonance "
          f"{ip['predicted']['resonance_hz']:.3f} Hz):")
    print(line("in-process", ip, ip_wall))
    print(f"    in-process goal x200: ratio {ip['real_time_factor'] / 200:.2f}")
    if a.skip_dds:
        return 0
    ls, ls_wall = run("--duration", d, "--real-time-factor", "0")
    print(line("lockstep, processes", ls, ls_wall))
    co, co_wall = run("--duration", d, "--real-time-factor", "0", "--composed")
    print(line("lockstep, composed", co, co_wall))
    same = ip["digest"] == ls["digest"] == co["digest"]
    print(f"    digests in-process = lockstep processes = composed: {same}")
    print(f"    lockstep goal x10: ratio {ls['real_time_factor'] / 10:.2f} (processes), "
          f"{co['real_time_factor'] / 10:.2f} (composed)")
    print(f"    composed / processes at the default tick: "
          f"x{co['real_time_factor'] / ls['real_time_factor']:.2f} real-time factor, "
          f"x{ls_wall / co_wall:.2f} whole command")
    for tick in [t.strip() for t in a.ticks.split(",") if t.strip()]:
        tip, tip_wall = run("--duration", d, "--in-process", "--step", tick)
        print(line(f"in-process, tick {tick} s", tip, tip_wall))
        tls, tls_wall = run("--duration", d, "--real-time-factor", "0", "--step", tick)
        print(line(f"processes, tick {tick} s", tls, tls_wall))
        tco, tco_wall = run("--duration", d, "--real-time-factor", "0", "--step", tick,
                            "--composed")
        print(line(f"composed, tick {tick} s", tco, tco_wall))
        print(f"    composed / processes at tick {tick} s: "
              f"x{tco['real_time_factor'] / tls['real_time_factor']:.2f} real-time factor, "
              f"x{tls_wall / tco_wall:.2f} whole command; the cores alone (in-process): "
              f"x{tip['real_time_factor']:.2f}")
        best = max(tls["real_time_factor"], tco["real_time_factor"])
        print(f"    tick {tick} s: goal x10 for the faster DDS mode: ratio {best / 10:.2f}; "
              f"digests equal: {tip['digest'] == tls['digest'] == tco['digest']}")
    if a.long > 0:
        L = str(a.long)
        lip, lip_wall = run("--duration", L, "--in-process")
        lls, lls_wall = run("--duration", L, "--real-time-factor", "0")
        print(f"{a.long:g} s mission, whole command: in-process {lip_wall:.1f} s (x"
              f"{lip['real_time_factor']:.1f} stepping), DDS lockstep {lls_wall:.1f} s (x"
              f"{lls['real_time_factor']:.1f}); ratio {lls_wall / lip_wall:.1f} (goal >= 10); "
              f"digests equal: {lip['digest'] == lls['digest']}")
    if a.rt_duration > 0:
        rt, _ = run("--duration", str(a.rt_duration), "--real-time-factor", "1")
        ticks = rt["clock"].get("ticks")
        print(f"real time x1: achieved x{fmt(rt['real_time_factor'])}, step overruns "
              f"{fmt(rt['clock'].get('step_overruns'), '.0f')} of {fmt(ticks, '.0f')} ticks, "
              f"control-loop lateness p50 {fmt(rt['clock'].get('lateness_p50_ms'), '.2f')} ms, "
              f"p99 {fmt(rt['clock'].get('lateness_p99_ms'), '.2f')} ms")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
