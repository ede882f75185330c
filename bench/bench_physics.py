"""Benchmarks of the physics core (prints figures and ratios against the targets).

Run: ``.venv/bin/python bench/bench_physics.py`` (single-threaded BLAS; takes ~30 s, plus a cold
numba compilation of ~5-10 s in a subprocess).

First the fin plant's tick (issue 14): one ``FinSimulator.step_block`` of 100 steps of 1 ms at the
default mission's conditions (baseline design, modal kinematics, blade model v2, electrical
ladder on, reference frequency at the drive frequency 2.789 Hz, 5.88 V, forward speed 1.2 mm/s:
what ``sim/plant_core.py`` calls every 0.1 s tick), through the compiled kernel and the numpy
reference; goal <= 100 us per tick (issue 14's x200 real time leaves ~0.5 ms per tick for two
fins, two drives, the vehicle and the bookkeeping) and >= 5x the numpy path. Then the kernel's
start-up in a fresh process: cold (empty numba cache, compiling) and warm (cache loaded), each
including ``import numba``.

Targets (issue 2): time-domain fin step (>= 3 modes, >= 20 blade elements) >= 50,000 steps/s on one
core via ``step_block``; batch frequency response >= 100,000 design-frequency points/s. The
baseline design has an ``electrical`` section, so the strip's current (issue 12) is computed in
every ``step_block`` row; one row repeats the blocks of 100 without it.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")  # one core (OPENBLAS_CORETYPE is left as found)

import math  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ipmc_fin_ros.physics import (  # noqa: E402
    BladeElementModel,
    FinSimulator,
    batch_resonance,
    batch_tip_response,
    design_arrays,
    load_design,
)


def _best(fn, repeat: int = 3) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


TICK_GOAL_US = 100.0
SPEEDUP_GOAL = 5.0

_STARTUP = """
import time
t0 = time.perf_counter()
import numpy as np
from ipmc_fin_ros.physics import FinSimulator, load_design
sim = FinSimulator(load_design("baseline"), 1e-3)
t1 = time.perf_counter()
sim.step_block(np.ones(100), 0.0)
t2 = time.perf_counter()
from ipmc_fin_ros.physics.simulator import kernel_status
print(t2 - t1, kernel_status())
"""


def _first_step(cache_dir: str) -> tuple[float, str]:
    """Seconds of the first step_block in a fresh process (import numba + load/compile)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir, PYTHONPATH=str(ROOT))
    env.pop("IPMC_FIN_NO_JIT", None)
    out = subprocess.run([sys.executable, "-c", _STARTUP], capture_output=True, text=True,
                         env=env, check=True, timeout=600).stdout.split(maxsplit=1)
    return float(out[0]), out[1].strip()


def _tick_rows() -> list[tuple[str, float, float | None, str]]:
    """Per-tick time of the default mission's plant block, compiled and numpy."""
    from ipmc_fin_ros.physics.electrical import CurrentLimitedAmplifier
    from ipmc_fin_ros.sim.plant_logic import SineSource

    d = load_design("baseline")
    amp, freq, speed, ticks = 5.88, 2.789, 0.0012, 300
    res: dict[bool, float] = {}
    for jit in (True, False):
        sim = FinSimulator(d, dt=1e-3, jit=jit)
        sim.set_reference_frequency(freq)
        src = SineSource()
        stage = CurrentLimitedAmplifier(rails=(-10.0, 10.0), current_limit=2.5)
        blocks = [src.samples(amp, freq, 0.0, 1e-3, 100) for _ in range(ticks + 20)]
        for v in blocks[:20]:  # settle the caches (and load the compiled kernel)
            sim.step_block(stage.apply(v, sim.circuit).voltage, speed)
        times = []
        for v in blocks[20:]:
            volts = stage.apply(v, sim.circuit).voltage  # as the plant does, not timed
            t0 = time.perf_counter()
            sim.step_block(volts, speed)
            times.append(time.perf_counter() - t0)
        res[jit] = float(np.median(times)) * 1e6
    # the whole plant core's tick around it (sim/plant_core.py: waveform, amplifier, the
    # block, ten FinState samples, the wrench), for the in-process budget of issue 14
    from ipmc_fin_ros.sim.plant_core import PlantCore
    from ipmc_fin_ros.sim.values import OdomValue, WaveformValue

    core = PlantCore(d, "left", current_limit=2.5)
    inputs = {"drive": WaveformValue(True, amp, freq, 0.0), "odom": OdomValue(u=speed)}
    times = []
    for k in range(ticks + 20):
        t0 = time.perf_counter()
        core.step((k + 1) * 100_000_000, 0.1, inputs)
        times.append(time.perf_counter() - t0)
    plant = float(np.median(times[20:])) * 1e6
    rows: list[tuple[str, float, float | None, str]] = [
        ("fin plant tick: step_block of 100 x 1 ms, compiled kernel (median)", res[True],
         TICK_GOAL_US, "us/tick"),
        ("same, numpy reference (FinSimulator(jit=False))", res[False], None, "us/tick"),
        ("speed-up of the kernel over numpy", res[False] / res[True], SPEEDUP_GOAL, "x"),
        ("whole PlantCore.step around it (one fin, compiled kernel)", plant, None, "us/tick"),
    ]
    return rows


def main() -> int:
    """Run the benchmarks and print the results."""
    d = load_design("baseline")
    tick = _tick_rows()
    print("fin plant tick at the default mission's conditions (baseline, 5.88 V, 2.789 Hz, "
          "U = 1.2 mm/s, 100 steps of 1 ms):")
    print(f"{'benchmark':66s} {'measured':>10s} {'goal':>8s} {'ratio':>7s}")
    for name, val, goal, unit in tick:
        if goal is None:
            g, r = "-", "-"
        elif unit == "us/tick":
            g, r = f"<= {goal:.0f}", f"{goal / val:.2f}"
        else:
            g, r = f">= {goal:.0f}", f"{val / goal:.2f}"
        print(f"{name:66s} {val:10.1f} {g:>8s} {r:>7s}  {unit}")
    with tempfile.TemporaryDirectory(prefix="numba_cache_") as cache:
        cold, status = _first_step(cache)
        warm, _ = _first_step(cache)
    print(f"kernel start-up in a fresh process ({status}): cold (compiling) {cold:.2f} s, "
          f"warm (cache loaded) {warm:.2f} s, each including import numba")
    print()
    print(
        f"design {d.name}: {d.n_modes} modes, {d.n_elements} blade elements, "
        f"coefficients {d.force_coefficients}"
    )
    rows = []

    sim = FinSimulator(d, dt=1e-3)
    f = sim.reference_frequency
    n = 200_000
    v = 6.0 * np.cos(2 * math.pi * f * np.arange(n) * 1e-3)
    sim.step_block(v[:2000], 0.1)  # warm the caches
    for blk in (n, 1000, 100):

        def run(blk: int = blk) -> None:
            for k in range(0, n, blk):
                sim.step_block(v[k : k + blk], 0.1)

        el = _best(run, 2)
        rows.append((f"step_block (blocks of {blk}), blade on", n / el, 50_000.0, "steps/s"))

    # the electrical model's share: the same blocks of 100 without it, and the ladder alone
    sim_ne = FinSimulator(d.replace(electrical=None), dt=1e-3)
    sim_ne.step_block(v[:2000], 0.1)

    def run_ne() -> None:
        for k in range(0, n, 100):
            sim_ne.step_block(v[k : k + 100], 0.1)

    el = _best(run_ne, 2)
    rows.append(("step_block (blocks of 100), blade on, electrical off", n / el, None, "steps/s"))
    if sim.circuit is not None:
        circ = sim.circuit.copy()

        def run_circ() -> None:
            for k in range(0, n, 100):
                circ.step_block(v[k : k + 100])

        el = _best(run_circ, 2)
        rows.append(
            (
                f"strip circuit alone ({circ.n_sections}-section ladder), blocks of 100",
                n / el,
                None,
                "steps/s",
            )
        )

    m = 5000
    el = _best(lambda: [sim.step(6.0, 0.1) for _ in range(m)], 2)
    rows.append(("step() one at a time, blade on", m / el, 50_000.0, "steps/s"))

    sim0 = FinSimulator(d, dt=1e-3, blade=False)
    el = _best(lambda: sim0.step_block(v, 0.1), 2)
    rows.append(("step_block structure only (no blade)", n / el, None, "steps/s"))

    kw = design_arrays(d)
    nd, nf = 2000, 200
    rng = np.random.default_rng(0)
    kw["thickness"] = rng.uniform(0.1e-3, 0.5e-3, nd)[:, None]
    kw["length"] = rng.uniform(0.02, 0.05, nd)[:, None]
    kw["chord"] = rng.uniform(0.004, 0.026, nd)[:, None]
    freqs = np.linspace(0.5, 50.0, nf)[None, :]
    el = _best(lambda: batch_tip_response(freqs, voltage=6.0, **kw), 3)
    rows.append(
        (
            f"batch frequency response ({nd} designs x {nf} freqs)",
            nd * nf / el,
            100_000.0,
            "points/s",
        )
    )

    kw1 = dict(kw)
    for k in ("thickness", "length", "chord"):
        kw1[k] = kw[k][:, 0]
    el = _best(lambda: batch_resonance(**kw1), 2)
    rows.append(
        (f"batch resonance search ({nd} designs, golden section)", nd / el, None, "designs/s")
    )

    bem = BladeElementModel(
        d.length, d.chord, d.n_elements, d.pitch_amplitude, coefficients=d.force_coefficients
    )
    phi0 = np.linspace(0.01, 0.1, 500)
    el = _best(lambda: bem.cycle_mean(phi0, 2.8, 0.1, n_samples=64), 2)
    rows.append(
        ("blade cycle_mean (64 samples/cycle), vectorised", phi0.size / el, None, "cycles/s")
    )

    print(f"{'benchmark':58s} {'measured':>14s} {'target':>10s} {'ratio':>7s}")
    for name, val, target, unit in rows:
        tgt = f"{target:,.0f}" if target else "-"
        ratio = f"{val / target:.2f}" if target else "-"
        print(f"{name:58s} {val:14,.0f} {tgt:>10s} {ratio:>7s}  {unit}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
