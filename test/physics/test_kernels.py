"""The compiled time-domain kernel against the numpy reference (``physics._kernels``).

``FinSimulator(..., jit=False)`` steps the vectorised numpy implementation (the reference, also
the fallback without numba); ``jit=True`` the numba kernel. Driven with the same voltages, the
two must give every output and every state carried between blocks to 1e-12 of the signal's
scale: every design, still water (every element's Wagner growth restarts at each stroke
reversal), a speed at which only the outer span's flow reverses, a speed at which none does,
odd block sizes across the kernel's chunks, the model variants, both pitch laws (the designs'
proportional one and the phase-locked ``fixed`` one), run-time changes, state moved
between the two, single steps. (The kernel replaces the reference's block Toeplitz maps by the
step recursion and sums in its own order: they agree to ~1e-13, not bit for bit.)
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ipmc_fin_ros.physics import FinSimulator, _kernels, load_design

pytest.importorskip("numba")
pytestmark = pytest.mark.skipif(not _kernels.jit_enabled(), reason="IPMC_FIN_NO_JIT is set")

RTOL = 1e-12
DESIGNS = ("baseline", "gomphosus_varius", "scarus_frenatus", "stethojulis_trilineata")
FIELDS = ("tip_deflection", "tip_velocity", "flapping_angle", "flapping_rate", "thrust", "lift",
          "power", "thrust_moment", "current")
ROOT = Path(__file__).resolve().parents[2]


def _pair(design, **kw):
    ref = FinSimulator(design, jit=False, **kw)
    jit = FinSimulator(design, jit=True, **kw)
    assert not ref.jit and jit.jit
    return ref, jit


def _voltages(sim: FinSimulator, n: int, amplitude: float = 6.0, start: int = 0) -> np.ndarray:
    k = np.arange(start, start + n)
    return amplitude * np.sin(2.0 * math.pi * sim.reference_frequency * (k + 1) * sim.dt)


def _close(name: str, got: np.ndarray, want: np.ndarray) -> None:
    got, want = np.asarray(got, float), np.asarray(want, float)
    assert got.shape == want.shape, name
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want), err_msg=name)
    ok = ~np.isnan(want)
    if not ok.any():
        return
    scale = float(np.max(np.abs(want[ok])))
    err = float(np.max(np.abs(got[ok] - want[ok])))
    assert err <= RTOL * scale, f"{name}: max error {err:.3e} of scale {scale:.3e}"


def _compare_blocks(ref_blocks, jit_blocks) -> None:
    for key in FIELDS + ("time", "voltage"):
        _close(key, np.concatenate([getattr(b, key) for b in jit_blocks]),
               np.concatenate([getattr(b, key) for b in ref_blocks]))
    # the thrust radius is moment / thrust: compare it weighted by the thrust (what a moment
    # computed from it sees); where the thrust crosses zero the ratio itself is ill-conditioned
    t_ref = np.concatenate([b.thrust for b in ref_blocks])
    r_ref = np.concatenate([b.thrust_radius for b in ref_blocks])
    r_jit = np.concatenate([b.thrust_radius for b in jit_blocks])
    np.testing.assert_array_equal(np.isnan(r_jit), np.isnan(r_ref))
    ok = ~np.isnan(r_ref)
    if ok.any():
        length = float(np.max(r_ref[ok])) or 1.0
        wmax = float(np.max(np.abs(t_ref[ok]))) or 1.0
        err = np.abs(r_jit[ok] - r_ref[ok]) * np.abs(t_ref[ok])
        assert float(np.max(err)) <= RTOL * length * wmax


def _compare_states(ref: FinSimulator, jit: FinSimulator) -> None:
    a, b = ref.get_state(), jit.get_state()
    assert b["time"] == pytest.approx(a["time"], rel=1e-15)
    assert b["reference_frequency"] == a["reference_frequency"]
    _close("x", b["x"], a["x"])
    _close("u_prev", b["u_prev"], a["u_prev"])
    wa, wb = a["blade_state"], b["blade_state"]
    assert (wa is None) == (wb is None)
    if wa is not None:
        assert wb.time == pytest.approx(wa.time, rel=1e-15)
        _close("phi_dot", [wb.phi_dot], [wa.phi_dot])
        for key in ("semichords", "speed", "stroke_velocity", "impulse"):
            va, vb = getattr(wa, key), getattr(wb, key)
            assert (va is None) == (vb is None), key
            if va is not None:
                _close(key, vb, va)
        assert (wa.pitch_rate is None) == (wb.pitch_rate is None)
        if wa.pitch_rate is not None:
            _close("pitch_rate", [wb.pitch_rate], [wa.pitch_rate])
    ca, cb = a["circuit"], b["circuit"]
    assert (ca is None) == (cb is None)
    if ca is not None:
        _close("circuit", cb["modal"], ca["modal"])
        assert cb["last_voltage"] == ca["last_voltage"]


def _run(ref, jit, sizes, speed, amplitude=6.0):
    ref_blocks, jit_blocks, s_hist = [], [], []
    k = 0
    for n in sizes:
        v = _voltages(ref, n, amplitude, k)
        k += n
        ref_blocks.append(ref.step_block(v, speed))
        jit_blocks.append(jit.step_block(v, speed))
        s_hist.append(ref.get_state()["blade_state"].semichords.copy())
    return ref_blocks, jit_blocks, np.array(s_hist)


def _tip_stroke_speed(design) -> float:
    sim = FinSimulator(design, dt=1e-3, jit=False, blade=False)
    blk = sim.step_block(_voltages(sim, 2000))
    return float(np.max(np.abs(blk.tip_velocity[1000:])))


@pytest.mark.parametrize("name", DESIGNS)
@pytest.mark.parametrize("regime", ["still", "partial", "no_reversal"])
def test_kernel_equals_reference(name: str, regime: str) -> None:
    d = load_design(name)
    a_tip = _tip_stroke_speed(d)
    speed = {"still": 0.0, "partial": 0.5 * a_tip, "no_reversal": 3.0 * a_tip}[regime]
    ref, jit = _pair(d, dt=1e-3)
    ref_b, jit_b, s = _run(ref, jit, [100] * 40, speed)
    _compare_blocks(ref_b, jit_b)
    _compare_states(ref, jit)
    # the regime is the one meant: an element restarted its Wagner growth if its distance
    # since the last restart ever fell between two block ends
    restarted = np.any(np.diff(s, axis=0) < 0.0, axis=0)
    if regime == "still":
        assert restarted.all()
    elif regime == "partial":
        assert restarted[-1] and not restarted[0]
    else:
        assert not restarted.any()


@pytest.mark.parametrize("speed", [0.0, 0.01])
def test_block_boundaries(baseline, speed: float) -> None:
    """Odd block sizes (1 step, short blocks, blocks across the kernel's 1024-sample chunks)."""
    sizes = [1, 7, 37, 48, 100, 1500, 3, 256, 2049, 1]
    ref, jit = _pair(baseline, dt=1e-3)
    ref_b, jit_b, _ = _run(ref, jit, sizes, speed)
    _compare_blocks(ref_b, jit_b)
    _compare_states(ref, jit)
    # and the kernel alone does not depend on how the steps are cut into blocks
    one = FinSimulator(baseline, dt=1e-3, jit=True)
    blk = one.step_block(_voltages(one, sum(sizes)), speed)
    for key in FIELDS:
        _close(key, getattr(blk, key), np.concatenate([getattr(b, key) for b in jit_b]))
    _compare_states(one, jit)


@pytest.mark.parametrize(
    "changes",
    [
        {"blade_model": "v1", "kinematics": "rigid"},
        {"blade_model": "v1"},
        {"kinematics": "rigid"},
        {"force_coefficients": "flatplate_highre"},
        {"force_coefficients": "wang2004"},
        {"pitch_phase": 1.0},
        {"pitch_phase": math.pi},
        {"pitch_amplitude": 0.0},
        {"pitch_law": "fixed"},
        {"pitch_law": "fixed", "pitch_phase": 1.0},
        {"pitch_law": "fixed", "kinematics": "rigid", "blade_model": "v1"},
        {"reference_flap": math.radians(1.0)},
        {"electrical": None},
    ],
    ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()),
)
def test_variants(baseline, changes: dict) -> None:
    d = baseline.replace(**changes)
    for speed in (0.0, 0.01):
        ref, jit = _pair(d, dt=1e-3)
        ref_b, jit_b, _ = _run(ref, jit, [100] * 20, speed)
        _compare_blocks(ref_b, jit_b)
        _compare_states(ref, jit)


@pytest.mark.parametrize("name", ["baseline", "gomphosus_varius"])
def test_pitch_laws_away_from_the_reference_flap(name: str) -> None:
    """Both pitch laws at 2 V (a third of the reference flap), where they differ: the kernel
    follows the law it is given (proportional: a third of the pitch; fixed: all of it)."""
    thrust = {}
    for law in ("proportional", "fixed"):
        d = load_design(name).replace(pitch_law=law)
        ref, jit = _pair(d, dt=1e-3)
        ref_b, jit_b, _ = _run(ref, jit, [100] * 30, 0.0, amplitude=2.0)
        _compare_blocks(ref_b, jit_b)
        _compare_states(ref, jit)
        thrust[law] = np.concatenate([b.thrust for b in jit_b])[-1000:].mean()
    # the comparison means something: the two laws give different thrusts here
    assert abs(thrust["proportional"] - thrust["fixed"]) > 0.05 * abs(thrust["fixed"])


def test_run_time_changes(baseline) -> None:
    """Re-discretisation, a stiffer strip (blade state kept), a longer one (blade state reset)."""
    ref, jit = _pair(baseline, dt=1e-3)
    blocks = ([], [])
    k = 0

    def advance(n_blocks: int, speed: float) -> None:
        nonlocal k
        for _ in range(n_blocks):
            v = _voltages(ref, 100, 6.0, k)
            k += 100
            blocks[0].append(ref.step_block(v, speed))
            blocks[1].append(jit.step_block(v, speed))

    advance(10, 0.0)
    for sim in (ref, jit):
        sim.set_reference_frequency(2.9)
    advance(10, 0.005)
    for sim in (ref, jit):
        sim.set_parameters(youngs_modulus=1.3 * baseline.youngs_modulus)
    advance(10, 0.005)
    _compare_states(ref, jit)
    for sim in (ref, jit):
        sim.set_parameters(length=1.2 * baseline.length)
    assert ref.get_state()["blade_state"] is None and jit.get_state()["blade_state"] is None
    advance(10, 0.0)
    _compare_blocks(*blocks)
    _compare_states(ref, jit)


def test_state_moves_between_the_two(baseline) -> None:
    """A state saved by one engine continues in the other (the Wagner state converts)."""
    ref, jit = _pair(baseline, dt=1e-3)
    _run(ref, jit, [100] * 8, 0.0)
    ref2 = FinSimulator(baseline, dt=1e-3, jit=False)
    jit2 = FinSimulator(baseline, dt=1e-3, jit=True)
    ref2.set_state(jit.get_state())
    jit2.set_state(ref.get_state())
    ref_b, jit_b, _ = _run(ref2, jit2, [100] * 8, 0.0)
    _compare_blocks(ref_b, jit_b)
    _compare_states(ref2, jit2)
    # the kernel's own round trip is exact
    st = jit2.get_state()
    s1 = jit2.step(3.0, 0.01)
    jit2.set_state(st)
    assert jit2.step(3.0, 0.01) == s1


def test_single_steps_and_structure_only(baseline) -> None:
    ref, jit = _pair(baseline, dt=1e-3)
    v = _voltages(ref, 300)
    one_ref = [ref.step(x, 0.01) for x in v]
    one_jit = [jit.step(x, 0.01) for x in v]
    for key in FIELDS + ("time",):
        _close(key, [getattr(s, key) for s in one_jit], [getattr(s, key) for s in one_ref])
    ref, jit = _pair(baseline, dt=1e-3, blade=False)
    ref_b, jit_b = ref.step_block(v, 0.0), jit.step_block(v, 0.0)
    _compare_blocks([ref_b], [jit_b])
    assert np.all(np.isnan(jit_b.thrust)) and np.all(np.isnan(jit_b.power))


def _python(code: str, **env: str) -> str:
    full = dict(os.environ, PYTHONPATH=str(ROOT))
    full.pop("IPMC_FIN_NO_JIT", None)
    full.update(env)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=full,
                         cwd=ROOT, timeout=240)
    assert res.returncode == 0, res.stderr
    return res.stdout.strip()


_PROBE = """
import sys
import numpy as np
import ipmc_fin_ros.physics as p
from ipmc_fin_ros.physics import _kernels
sim = p.FinSimulator(p.load_design("baseline"), 1e-3)
before = "numba" in sys.modules
sim.step_block(np.ones(10), 0.0)
print(before, "numba" in sys.modules, sim.jit, _kernels.JIT_STATUS)
"""


def test_numba_imported_only_when_stepping() -> None:
    out = _python(_PROBE)
    before, after, jit, status = out.split(" ", 3)
    assert (before, after, jit) == ("False", "True", "True")
    assert status.startswith("numba ")


def test_environment_switches_the_kernel_off() -> None:
    out = _python(_PROBE, IPMC_FIN_NO_JIT="1")
    before, after, jit, status = out.split(" ", 3)
    assert (before, after, jit) == ("False", "False", "False")
    assert status == "numpy (IPMC_FIN_NO_JIT=1)"


_NO_CACHE = """
import logging
from ipmc_fin_ros.physics import _kernels
real, calls = _kernels._import_kernels, []
def refuse_once():
    calls.append(1)
    if len(calls) == 1:  # what numba raises where no cache directory is writable
        raise RuntimeError("cannot cache function 'f': no locator available for file 'x.py'")
    return real()
_kernels._import_kernels = refuse_once
logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(message)s")
mod = _kernels.get()
print(_kernels.CACHE, type(mod.sim_block._cache).__name__, "|", _kernels.JIT_STATUS)
"""


def test_no_writable_cache_compiles_in_the_process() -> None:
    """Where numba can write no cache, the kernel is imported uncached (and still used)."""
    res = subprocess.run([sys.executable, "-c", _NO_CACHE], capture_output=True, text=True,
                         env=dict(os.environ, PYTHONPATH=str(ROOT)), cwd=ROOT, timeout=240)
    assert res.returncode == 0, res.stderr
    head, status = res.stdout.strip().split(" | ")
    assert head == "False NullCache"
    assert status.endswith("(no writable cache: compiled in this process)")
    assert "WARNING" in res.stderr and "NUMBA_CACHE_DIR" in res.stderr
