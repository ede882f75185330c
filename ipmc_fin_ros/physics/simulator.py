"""Time-domain fin simulator: exact zero-order-hold discretisation of the modal model.

State ``x = [q_1..q_N, q_1'..q_N', z_1..z_n]``: the modal coordinates (m), their rates (m/s) and the
states of the coupling low-pass ``d(s)`` (V). Continuous model::

    q_i'' = -w_i^2 q_i - (c_v / m) q_i' + phi_i'(1) / (m L^2) * M,     m = rho A + m_a
    M     = g z_n,   g = d0 k^n E b h / 2                               (uniform moment)
    z_1'  = w' (V - z_1),  z_k' = w' (z_{k-1} - z_k)                    (coupling sections)
    w_tip = sum_i phi_i(1) q_i + R M                                    (R: static residual)

``m_a = m_d Gamma_r(w_r)`` and ``c_v = m_d w_r Gamma_i(w_r)`` are evaluated at a reference
frequency ``f_r`` (:meth:`FinSimulator.set_reference_frequency`; default the first wet natural
frequency; the ROS plant sets it to the drive frequency), so the sinusoidal steady state at ``f_r``
equals :meth:`FinModel.frequency_response` exactly. For ``alpha = 1`` the coupling state makes
``d(w)`` exact at every frequency; for other ``alpha`` see
:func:`~ipmc_fin_ros.physics.coupling.rational_coupling_sections`.

The discretisation is ``expm`` of the augmented matrix ``[[A, B], [0, 0]] dt``: exact for a
voltage held over each step and stable for any ``dt``. :meth:`FinSimulator.step_block` advances
many steps at once with precomputed matrix powers (a lower-triangular Toeplitz map from the
voltages to the tip outputs), then calls the blade-element model vectorised over the block
(in cache-sized chunks, Wagner state carried).

The flap angle handed to the blade model is ``phi = atan(w_tip / L)`` with its exact first three
time derivatives from the state derivative (``x' = A x + B V``, ``x'' = A x'``, ``x''' = A x''`` for
a held voltage): it drives the pitch law (the design's ``pitch_law``: proportional to it, or locked
to its phase; ``f_r`` is the law's reference frequency, always > 0 here) and, with the ``'rigid'``
kinematics, the rotation of the rigid plate. With the ``'modal'`` kinematics (default) the blade
elements move with the beam's own deflected shape at their midpoints ``r_i``: ``w(r_i) = sum_k
phi_k(r_i/L) q_k + R(r_i) M`` (``R``: the static residual of the truncated modes, as in the
frequency response), its slope likewise, and the rates from the same state derivatives -- one output
matrix over the state trajectory of the block.

The strip's current (``FinBlock.current``) comes from its electrical ladder
(:class:`~ipmc_fin_ros.physics.electrical.CircuitStepper`, built from ``design.electrical``),
stepped alongside with the same voltages — as a first-order hold (each voltage is the value at
the end of its step, linear in between), which a resistive load needs; the coupling is one-way
(the circuit does not see the motion).

Two implementations of the same model: the vectorised numpy code below (the reference; used with
``jit=False``, ``IPMC_FIN_NO_JIT=1`` or without numba) and a compiled numba kernel
(:mod:`ipmc_fin_ros.physics._kernels_numba`, used by default when numba imports: the state
recursion, output map, span kinematics and blade forces of a block in one call, ~8x faster on
a 100-step block). They agree to rounding (tested to 1e-12 of every output's and state's scale,
``test/physics/test_kernels.py``), not bit for bit; numba is imported at the first step
(:func:`warm_up_kernels` to do it earlier), :func:`kernel_status` says which one runs.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm

from ipmc_fin_ros.errors import ConfigError
from ipmc_fin_ros.physics import _kernels
from ipmc_fin_ros.physics.blade import (
    BladeElementModel,
    SpanKinematics,
    WagnerState,
    flap_angle_from_tip,
)
from ipmc_fin_ros.physics.coefficients import ForceCoefficients
from ipmc_fin_ros.physics.coupling import rational_coupling_sections
from ipmc_fin_ros.physics.design import CONTROLLABLE_PARAMETERS, FinDesign, check_frequency
from ipmc_fin_ros.physics.electrical import CircuitStepper, strip_circuit
from ipmc_fin_ros.physics.hydro import displaced_mass_per_length, hydrodynamic_function
from ipmc_fin_ros.physics.modes import mode_set
from ipmc_fin_ros.physics.response import batch_natural_frequency, design_arrays

__all__ = [
    "FinBlock",
    "FinSample",
    "FinSimulator",
    "StateSpace",
    "kernel_status",
    "state_space",
    "warm_up_kernels",
]

_BLOCK = 256
_SHORT = 48
_BLADE_CHUNK = 1024
_TOEPLITZ_CELLS = 2_000_000  # bound of the block map's size (states x steps x steps)
_EMPTY2 = np.empty((0, 0))  # the span maps of the rigid kinematics (kernel argument)


def warm_up_kernels() -> str:
    """Import numba and load (or compile) the simulator's compiled kernels now.

    The first :meth:`FinSimulator.step_block` of a process otherwise pays it: ~0.5 s with numba's
    cache in place (import + load), a few seconds where it must compile. A process that waits at
    start-up anyway (a node waiting for discovery) can call this first. Without numba, or with
    ``IPMC_FIN_NO_JIT=1``, it only records that the numpy path is used.

    Returns
    -------
    str
        :func:`kernel_status`.
    """
    return _kernels.warm_up()


def kernel_status() -> str | None:
    """How the time-domain simulator steps: ``"numba 0.68.1"``, ``"numpy (...)"``, or None.

    None until a simulator has stepped (or :func:`warm_up_kernels` ran) in this process.
    """
    return _kernels.JIT_STATUS


@dataclass(frozen=True)
class StateSpace:
    """Continuous state-space model of one fin at a reference frequency.

    Attributes
    ----------
    a, b : ndarray
        ``x' = a x + b V`` (``b`` has shape ``(n,)``).
    c_tip : ndarray
        ``w_tip = c_tip x`` [m].
    n_modes, n_coupling : int
        Sizes of the modal and coupling parts.
    moment_gain : float
        ``M = moment_gain * z_n`` [N m / V].
    reference_frequency : float
        f_r [Hz].
    """

    a: NDArray[np.float64]
    b: NDArray[np.float64]
    c_tip: NDArray[np.float64]
    n_modes: int
    n_coupling: int
    moment_gain: float
    reference_frequency: float


def state_space(design: FinDesign, reference_frequency: float) -> StateSpace:
    """Build the continuous state-space model (see module docstring).

    Parameters
    ----------
    design : FinDesign
        The fin.
    reference_frequency : float
        f_r [Hz] where Gamma (added mass, damping) and a fractional coupling are evaluated.

    Returns
    -------
    StateSpace
        The model.
    """
    ms = mode_set(design.n_modes)
    n = ms.n
    L, b, h = design.length, design.chord, design.thickness
    ei = design.flexural_rigidity
    gamma = complex(
        hydrodynamic_function(
            design.hydro_function,
            reference_frequency,
            b,
            design.water.density,
            design.water.viscosity,
        )
    )
    md = float(displaced_mass_per_length(b, design.water.density))
    m = design.mass_per_length + md * gamma.real
    c = md * 2.0 * math.pi * reference_frequency * gamma.imag
    nc, fp, k = rational_coupling_sections(
        design.coupling.order, design.coupling.corner_frequency, reference_frequency
    )
    wp = 2.0 * math.pi * fp
    g = design.coupling_d0_effective() * k**nc * design.youngs_modulus * b * h / 2.0
    ns = 2 * n + nc
    a = np.zeros((ns, ns))
    bb = np.zeros(ns)
    w2 = ei * ms.beta_l**4 / (m * L**4)
    a[:n, n : 2 * n] = np.eye(n)
    a[n : 2 * n, :n] = -np.diag(w2)
    a[n : 2 * n, n : 2 * n] = -np.eye(n) * (c / m)
    a[n : 2 * n, ns - 1] = ms.tip_slope / (m * L**2) * g
    for j in range(nc):
        a[2 * n + j, 2 * n + j] = -wp
        if j > 0:
            a[2 * n + j, 2 * n + j - 1] = wp
    bb[2 * n] = wp
    ct = np.zeros(ns)
    ct[:n] = ms.tip
    if design.static_correction:
        ct[ns - 1] = L**2 / ei * (0.5 - float(ms.moment_tip_gain.sum())) * g
    return StateSpace(a, bb, ct, n, nc, g, float(reference_frequency))


@dataclass(frozen=True)
class FinSample:
    """One simulator sample (at the end of a step).

    Attributes
    ----------
    time : float
        t [s].
    voltage : float
        Voltage held over the step [V].
    tip_deflection : float
        w(L) [m].
    tip_velocity : float
        dw(L)/dt [m/s].
    flapping_angle : float
        ``atan(w(L)/L)`` [rad].
    flapping_rate : float
        d(flapping angle)/dt [rad/s].
    thrust, lift : float
        Hydrodynamic forces of the fin [N] (thrust +x forward, lift +z).
    power : float
        Hydrodynamic power [W].
    thrust_radius : float
        Spanwise centre of thrust [m].
    thrust_moment : float
        ``sum r dT`` about the fin root [N m] (exact; use it for yaw moments).
    current : float
        Strip current at the end of the step [A] (electrical model,
        :mod:`~ipmc_fin_ros.physics.electrical`; NaN if the design has no ``electrical`` section).
    """

    time: float
    voltage: float
    tip_deflection: float
    tip_velocity: float
    flapping_angle: float
    flapping_rate: float
    thrust: float
    lift: float
    power: float
    thrust_radius: float
    thrust_moment: float
    current: float = math.nan


@dataclass(frozen=True)
class FinBlock:
    """A block of samples; every attribute is an array of length ``n`` (see :class:`FinSample`)."""

    time: NDArray[np.float64]
    voltage: NDArray[np.float64]
    tip_deflection: NDArray[np.float64]
    tip_velocity: NDArray[np.float64]
    flapping_angle: NDArray[np.float64]
    flapping_rate: NDArray[np.float64]
    thrust: NDArray[np.float64]
    lift: NDArray[np.float64]
    power: NDArray[np.float64]
    thrust_radius: NDArray[np.float64]
    thrust_moment: NDArray[np.float64]
    current: NDArray[np.float64] = field(default_factory=lambda: np.empty(0))

    def __len__(self) -> int:
        """Return the number of samples."""
        return int(self.time.size)

    def sample(self, i: int) -> FinSample:
        """Return sample ``i`` as a :class:`FinSample`."""
        return FinSample(**{k: float(getattr(self, k)[i]) for k in FinSample.__dataclass_fields__})


class _KernelBlade:
    """Parameters and Wagner state of one fin for the compiled kernels (``_kernels_numba``).

    ``bp``, ``bf``, ``bst``: the float parameters, the integer switches and the Wagner state
    buffer of the module docstring of :mod:`ipmc_fin_ros.physics._kernels_numba`. ``live``: the
    buffer holds the current state (else the simulator's ``WagnerState`` does).
    """

    __slots__ = ("bp", "bf", "r", "bst", "n", "live")

    def __init__(self, bp: NDArray[np.float64], bf: NDArray[np.int64], r: NDArray[np.float64]):
        self.bp = bp
        self.bf = bf
        self.r = np.ascontiguousarray(r, dtype=np.float64)
        self.n = int(self.r.size)
        self.bst = np.zeros(6 + 5 * self.n)
        self.live = False

    @classmethod
    def of(cls, bem: Any, modal: bool) -> _KernelBlade | None:
        """The kernel form of a blade model, or None if only the numpy path knows it."""
        if type(bem) is not BladeElementModel:
            return None
        co = bem.coefficients
        if type(co) is not ForceCoefficients or co.kind not in ("sinusoidal", "flat_plate"):
            return None
        keys = (
            ("l0", "l1", "l2", "l3", "d0", "d1", "d2", "d3")
            if co.kind == "sinusoidal"
            else ("k1", "k2", "a_s", "a_ds", "da", "cd0", "cd90")
        )
        cpar = [float(co.params[k]) for k in keys] + [0.0] * (8 - len(keys))
        bp = np.array(
            [
                0.0,  # speed, set per call
                0.0,  # reference frequency, set per call
                bem.pitch_amplitude,
                math.cos(bem.pitch_phase),
                math.sin(bem.pitch_phase),
                bem._xc,
                bem._inv_c,
                bem._k,
                bem._ma,
                bem._ia,
                bem.chord,
                bem.length,
                *cpar,
                bem.pitch_gain,
            ],
            dtype=np.float64,
        )
        bf = np.array(
            [
                bem.wagner,
                bem.circulatory,
                bem.added_mass,
                bem.added_mass_form == "impulse",
                True,  # the simulator's added_mass_rate="difference"
                bem.wagner_reset == "flow",
                bem.wagner_on_drag,
                bem.pitch_power,
                0 if co.kind == "sinusoidal" else 1,
                modal,
                True,
                bem.pitch_law == "proportional",
            ],
            dtype=np.int64,
        )
        return cls(bp, bf, bem._r)

    @classmethod
    def structure_only(cls) -> _KernelBlade:
        """Switches for a simulator without the blade model (forces NaN)."""
        bp = np.zeros(21)
        bf = np.zeros(12, dtype=np.int64)
        return cls(bp, bf, np.zeros(0))

    def load(self, state: WagnerState | None) -> None:
        """Write ``state`` (None: from rest) into the buffer (``forces``' checks)."""
        b, n = self.bst, self.n
        b[:] = 0.0
        if state is not None:
            if np.shape(state.semichords) != (n,) or np.shape(state.speed) != (n,):
                raise ConfigError("state", f"WagnerState is for another element count (need {n})")
            b[0] = 1.0
            b[1] = float(state.time)
            b[2] = float(state.phi_dot)
            b[6 : 6 + n] = state.semichords
            b[6 + n : 6 + 2 * n] = state.speed
            if state.stroke_velocity is not None:
                b[3] = 1.0
                b[6 + 2 * n : 6 + 3 * n] = state.stroke_velocity
            if state.impulse is not None and state.pitch_rate is not None:
                if np.shape(state.impulse) != (2, n):
                    raise ConfigError("state", f"impulse must have shape (2, {n})")
                b[4] = 1.0
                b[5] = float(state.pitch_rate)
                b[6 + 3 * n : 6 + 5 * n] = np.asarray(state.impulse, dtype=float).ravel()
        self.live = True

    def wagner_state(self) -> WagnerState | None:
        """The buffer as the ``WagnerState`` that ``BladeElementModel.forces`` would return."""
        b, n = self.bst, self.n
        if b[0] == 0.0:
            return None
        am = b[4] != 0.0
        return WagnerState(
            float(b[1]),
            float(b[2]),
            b[6 : 6 + n].copy(),
            b[6 + n : 6 + 2 * n].copy(),
            b[6 + 2 * n : 6 + 3 * n].copy() if b[3] != 0.0 else None,
            b[6 + 3 * n : 6 + 5 * n].reshape(2, n).copy() if am else None,
            float(b[5]) if am else None,
        )


class FinSimulator:
    """Time-domain simulator of one fin (structure + coupling + blade-element hydrodynamics).

    Parameters
    ----------
    design : FinDesign
        The fin.
    dt : float
        Step [s] (> 0; any size is stable).
    reference_frequency : float, optional
        f_r [Hz]; default the first wet natural frequency.
    blade : bool
        Evaluate the blade-element forces (default). ``False`` returns NaN forces (structure only).
    jit : bool, optional
        Step through the compiled kernel (:mod:`ipmc_fin_ros.physics._kernels`) when it is
        available (numba installed, ``IPMC_FIN_NO_JIT`` unset): None (default) or True; False
        steps the numpy reference. Both give the same results to rounding (tested to 1e-12 of
        each signal's scale). :attr:`jit` says which one runs.
    """

    def __init__(
        self,
        design: FinDesign,
        dt: float,
        reference_frequency: float | None = None,
        blade: bool = True,
        *,
        jit: bool | None = None,
    ) -> None:
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise ConfigError("dt", f"must be a finite number > 0 s, got {dt!r}")
        self.dt = float(dt)
        self._use_blade = blade
        self._jit_wanted = jit is not False
        self.design = design.validate()
        self._fref = (
            float(batch_natural_frequency(**design_arrays(design))[0])
            if reference_frequency is None
            else float(reference_frequency)
        )
        check_frequency(self._fref, design, "reference_frequency")
        self._bem: Any = None
        self._kb: _KernelBlade | None = None  # the compiled kernels' parameters and state
        self._wagner: WagnerState | None = None
        self._circuit: CircuitStepper | None = None
        self._circuit_key: Any = None
        self.time = 0.0
        self._u_prev = np.zeros(2)  # the last two voltages [V]: u_(k-1), u_(k-2)
        self._build()
        self._x = np.zeros(self._ss.a.shape[0])

    # ------------------------------------------------------------------ model build
    def _build(self, keep_blade: bool = False) -> None:
        ss = state_space(self.design, self._fref)
        self._ss = ss
        n = ss.a.shape[0]
        aug = np.zeros((n + 1, n + 1))
        aug[:n, :n] = ss.a
        aug[:n, n] = ss.b
        e = expm(aug * self.dt)
        self._ad = np.ascontiguousarray(e[:n, :n])
        self._bd = np.ascontiguousarray(e[:n, n])
        a, b = ss.a, ss.b
        # outputs over the state trajectory: the tip deflection and its first three derivatives,
        # then (modal kinematics) the generalised coordinates g = [q_1..q_N, M] and two derivatives
        rows = [ss.c_tip]
        for _ in range(3):
            rows.append(rows[-1] @ a)
        # input terms of the k-th derivative: sum_j C A^(k-1-j) B u^(j), u the held voltage and
        # u^(1), u^(2) its backward differences -- the voltage steps' impulses smeared over the
        # step. Without them the static residual's direct path from V (tip ~ R M, M ~ z, z' ~ V)
        # leaves the acceleration 2 % low, and the added mass a non-zero mean (docs/blade.md).
        cb = [float(r @ b) for r in rows[:3]]  # c B, c A B, c A^2 B
        drow = [0.0, cb[0], cb[1], cb[2]]
        drow1 = [0.0, 0.0, cb[0], cb[1]]
        drow2 = [0.0, 0.0, 0.0, cb[0]]
        self._modal = self.design.kinematics == "modal" and self._use_blade
        nm = ss.n_modes
        if self._modal:
            g0 = np.zeros((nm + 1, n))
            g0[:nm, :nm] = np.eye(nm)
            g0[nm, n - 1] = ss.moment_gain
            g1 = g0 @ a
            g2 = g1 @ a
            cy = np.vstack([np.vstack(rows), g0, g1, g2])
            z = np.zeros(nm + 1)
            dy = np.concatenate([drow, z, g0 @ b, g1 @ b])
            dy1 = np.concatenate([drow1, z, z, g0 @ b])
            dy2 = np.concatenate([drow2, z, z, z])
            d = self.design  # the span maps depend on the design only, not on f_r: kept
            key = (d.n_modes, d.n_elements, d.length, d.flexural_rigidity, d.static_correction)
            if key != getattr(self, "_span_key", None):
                self._span_maps = self._span_matrices()
                self._span_key = key
        else:
            cy = np.vstack(rows)
            dy, dy1, dy2 = np.array(drow), np.array(drow1), np.array(drow2)
        self._cy = np.ascontiguousarray(cy)
        self._dy = dy
        # the v1 blade model reproduces the earlier time domain, held-input derivatives included
        rates = 0.0 if self.design.blade_model == "v1" else 1.0
        self._dy1 = dy1 * (rates / self.dt)
        self._dy2 = dy2 * (rates / (self.dt * self.dt))
        # the same maps for the compiled kernel: Ad^T, C_y^T, [d_y, d_y1, d_y2]
        self._kmats = (
            np.ascontiguousarray(self._ad.T),
            np.ascontiguousarray(self._cy.T),
            np.ascontiguousarray(np.vstack([self._dy, self._dy1, self._dy2])),
        )
        self._blocks: dict[int, tuple[Any, ...]] = {}
        if self._use_blade and not keep_blade:
            self._make_blade()
        elif not self._use_blade:
            self._kb = _KernelBlade.structure_only()
        self._build_circuit()

    def _build_circuit(self) -> None:
        """(Re)build the strip's electrical ladder when its parameters change; state kept."""
        d = self.design
        key = (d.electrical, d.length, d.chord, d.thickness, self.dt)
        if key == self._circuit_key:
            return
        self._circuit_key = key
        old = self._circuit
        if d.electrical is None:
            self._circuit = None
            return
        new = CircuitStepper(strip_circuit(d), self.dt, d.electrical.n_sections)
        if old is not None and old.n_sections == new.n_sections:
            new.state = old.state  # capacitor voltages carried over
        self._circuit = new

    @property
    def _blade_state(self) -> WagnerState | None:
        """The blade model's carry-over (a ``WagnerState``; None: from rest)."""
        kb = self._kb
        if kb is not None and kb.live:
            return kb.wagner_state()
        return self._wagner

    @_blade_state.setter
    def _blade_state(self, state: WagnerState | None) -> None:
        self._wagner = state
        if self._kb is not None:
            self._kb.live = False

    @property
    def circuit(self) -> CircuitStepper | None:
        """The strip's electrical ladder (None without an ``electrical`` design section)."""
        return self._circuit

    def _span_matrices(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(E_w, E_s)``, shape ``(N_el, n_modes + 1)``: element deflection / slope per ``g``."""
        d = self.design
        ms = mode_set(d.n_modes)
        n_el = d.n_elements
        xi = (np.arange(n_el, dtype=float) + 0.5) / n_el
        L, ei = d.length, d.flexural_rigidity
        ew = np.zeros((n_el, ms.n + 1))
        es = np.zeros((n_el, ms.n + 1))
        ew[:, : ms.n] = ms.shape(xi)
        es[:, : ms.n] = ms.slope(xi) / L
        if d.static_correction:
            g = ms.tip_slope / ms.beta_l**4
            ew[:, ms.n] = L**2 / ei * (0.5 * xi**2 - ms.shape(xi) @ g)
            es[:, ms.n] = L / ei * (xi - ms.slope(xi) @ g)
        return np.ascontiguousarray(ew.T), np.ascontiguousarray(es.T)

    def _make_blade(self) -> None:
        from ipmc_fin_ros.physics.response import blade_model_for

        self._bem = blade_model_for(self.design)
        self._kb = _KernelBlade.of(self._bem, self._modal)

    def _block_mats(self, k: int) -> tuple[Any, ...]:
        """Precomputed maps of the state trajectory over a block of ``k`` steps (cached per size).

        ``X[:, i]`` (the state after step ``i + 1``) ``= Ad^(i+1) x0 + sum_{j <= i} Ad^(i-j) Bd
        u_j``: returns ``(o, toe)`` with ``o[:, i, :] = Ad^(i+1)`` and ``toe[:, i, j] = Ad^(i-j)
        Bd`` (0 for ``j > i``).
        """
        got = self._blocks.get(k)
        if got is not None:
            return got
        n = self._ad.shape[0]
        powers = np.empty((k + 1, n, n))
        powers[0] = np.eye(n)
        for i in range(k):
            powers[i + 1] = self._ad @ powers[i]
        h = powers[:k] @ self._bd  # (k, n): Ad^m Bd
        lag = np.arange(k)[:, None] - np.arange(k)[None, :]
        hext = np.vstack([h, np.zeros((1, n))])
        toe = np.ascontiguousarray(np.moveaxis(hext[np.where(lag >= 0, lag, k)], 2, 0))
        o = np.ascontiguousarray(np.moveaxis(powers[1:], 0, 1))  # (n, k, n)
        got = (o, toe)
        self._blocks[k] = got
        return got

    # ------------------------------------------------------------------ parameters
    @property
    def reference_frequency(self) -> float:
        """f_r [Hz]."""
        return self._fref

    @property
    def state_space_model(self) -> StateSpace:
        """The continuous model currently used."""
        return self._ss

    @property
    def discrete_matrices(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(Ad, Bd)`` of the exact ZOH discretisation."""
        return self._ad.copy(), self._bd.copy()

    def set_reference_frequency(self, frequency_hz: float) -> None:
        """Re-evaluate Gamma and c_v (and a fractional coupling) at ``frequency_hz``; state kept.

        Parameters
        ----------
        frequency_hz : float
            f_r [Hz].
        """
        check_frequency(frequency_hz, self.design, "reference_frequency")
        f = float(frequency_hz)
        if f == self._fref:
            return
        self._fref = f
        self._rebuild_keep_state(self.design)

    def set_design(self, design: FinDesign) -> None:
        """Change parameters at run time (e.g. E, thickness, length); the modal state is kept.

        Modal coordinates ``q_i`` (tip deflection per mode, m) and rates are carried over; if the
        number of modes changes they are truncated or zero-padded. Coupling states are kept when the
        number of sections is unchanged. The Wagner state is kept unless the planform changes.

        Parameters
        ----------
        design : FinDesign
            The new design.
        """
        design.validate()
        self._rebuild_keep_state(design)

    def set_parameters(self, **changes: float) -> None:
        """Change run-time controllable parameters (``CONTROLLABLE_PARAMETERS``); state kept.

        Parameters
        ----------
        **changes : float
            ``youngs_modulus`` [Pa], ``thickness`` [m] and/or ``length`` [m].

        Raises
        ------
        ConfigError
            Unknown / not controllable parameter, or a value out of range.
        """
        for key in changes:
            if key not in CONTROLLABLE_PARAMETERS:
                raise ConfigError(
                    key, f"not a run-time parameter; controllable: {list(CONTROLLABLE_PARAMETERS)}"
                )
        self.set_design(self.design.replace(**changes))

    def _rebuild_keep_state(self, design: FinDesign) -> None:
        old, ss0 = self._x.copy(), self._ss

        def plan(d: FinDesign) -> tuple[Any, ...]:
            return (
                d.length,
                d.chord,
                d.n_elements,
                d.pitch_amplitude,
                d.pitch_phase,
                d.pitch_law,
                d.reference_flap,
                d.kinematics,
                d.blade_model,
                d.force_coefficients,
                d.water.density,
            )

        planform, oldplan = plan(design), plan(self.design)
        self.design = design
        self._build(keep_blade=planform == oldplan)
        if planform != oldplan:
            self._blade_state = None
        n0, n1 = ss0.n_modes, self._ss.n_modes
        x = np.zeros(self._ss.a.shape[0])
        m = min(n0, n1)
        x[:m] = old[:m]
        x[n1 : n1 + m] = old[n0 : n0 + m]
        if ss0.n_coupling == self._ss.n_coupling:
            x[2 * n1 :] = old[2 * n0 :]
        self._x = x

    # ------------------------------------------------------------------ state
    @property
    def state_vector(self) -> NDArray[np.float64]:
        """The structural state now (modal coordinates, rates, coupling states; a copy)."""
        return self._x.copy()

    def get_state(self) -> dict[str, Any]:
        """Return the complete state (deep copy): time, state vector, blade state, circuit."""
        return {
            "time": self.time,
            "x": self._x.copy(),
            "blade_state": copy.deepcopy(self._blade_state),
            "reference_frequency": self._fref,
            "circuit": None if self._circuit is None else self._circuit.get_state(),
            "u_prev": self._u_prev.copy(),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a state from :meth:`get_state` (exact round trip).

        Parameters
        ----------
        state : dict
            As returned by :meth:`get_state`.
        """
        x = np.asarray(state["x"], dtype=float)
        if x.shape != self._x.shape:
            raise ConfigError("state.x", f"must have shape {self._x.shape}, got {x.shape}")
        if float(state.get("reference_frequency", self._fref)) != self._fref:
            self.set_reference_frequency(float(state["reference_frequency"]))
        self._x = x.copy()
        self.time = float(state["time"])
        self._blade_state = copy.deepcopy(state.get("blade_state"))
        if self._circuit is not None:
            cx = state.get("circuit")
            if cx is None:
                self._circuit.reset()
            else:
                self._circuit.set_state(cx)
        self._u_prev = np.asarray(state.get("u_prev", (0.0, 0.0)), dtype=float).reshape(2).copy()

    @property
    def tip_deflection(self) -> float:
        """Current w(L) [m]."""
        return float(self._ss.c_tip @ self._x)

    # ------------------------------------------------------------------ stepping
    def _finish(
        self, t: NDArray[np.float64], v: NDArray[np.float64], y: NDArray[np.float64], speed: float
    ) -> FinBlock:
        L = self.design.length
        phi, phid, phidd, phiddd = flap_angle_from_tip(y[0] / L, y[1] / L, y[2] / L, y[3] / L)
        if self._use_blade and self._bem is not None:
            n = t.size
            thrust, lift, power, rad, mom = (np.empty(n) for _ in range(5))
            span: SpanKinematics | None = None
            if self._modal:
                ew, es = self._span_maps
                m1 = self._ss.n_modes + 1
                g0, g1, g2 = y[4 : 4 + m1], y[4 + m1 : 4 + 2 * m1], y[4 + 2 * m1 : 4 + 3 * m1]
                span = SpanKinematics(g1.T @ ew, g2.T @ ew, g0.T @ es, g1.T @ es)
            for a in range(0, n, _BLADE_CHUNK):  # cache-sized blade calls, Wagner state carried
                sl = slice(a, min(n, a + _BLADE_CHUNK))
                f = self._bem.forces(
                    t[sl],
                    phi[sl],
                    phid[sl],
                    phidd[sl],
                    speed,
                    self._fref,
                    state=self._blade_state,
                    phi_dddot=phiddd[sl],
                    span=None if span is None else SpanKinematics(*(x[sl] for x in span)),
                    added_mass_rate="difference",
                )
                self._blade_state = f.state
                thrust[sl] = f.thrust
                lift[sl] = f.lift
                power[sl] = f.power
                rad[sl] = f.thrust_radius
                mom[sl] = f.thrust_moment
        else:
            thrust = lift = power = rad = mom = np.full(t.shape, np.nan)
        return FinBlock(t, v, y[0], y[1], phi, phid, thrust, lift, power, rad, mom)

    @property
    def jit(self) -> bool:
        """Whether this simulator steps through the compiled kernels (imports numba if needed)."""
        return self._kernels() is not None

    def _kernels(self) -> Any:
        """The compiled kernel module when this simulator uses it, else None."""
        if not self._jit_wanted or self._kb is None:
            return None
        return _kernels.get()

    def _step_block_jit(self, kern: Any, v: NDArray[np.float64], speed: float) -> FinBlock:
        """``step_block`` through the compiled kernel (same model, same state)."""
        kb = self._kb
        assert kb is not None
        if not kb.live:
            kb.load(self._wagner)
        if kb.bst[0] != 0.0 and self.time + self.dt < kb.bst[1]:
            raise ConfigError(
                "t", f"block starts at {self.time + self.dt} s, before the state's {kb.bst[1]} s"
            )
        n = v.size
        if not (v.flags.c_contiguous and v.flags.writeable):  # one compiled signature
            v = np.array(v, dtype=np.float64)
        kb.bp[0] = speed
        kb.bp[1] = self._fref
        ew, es = self._span_maps if self._modal else (_EMPTY2, _EMPTY2)
        out = np.empty((10, n))
        adt, cyt, dys = self._kmats
        kern.sim_block(
            v, self.time, self.dt, adt, self._bd, cyt, dys, self._x, self._u_prev,
            self.design.length, ew, es, kb.r, kb.bp, kb.bf, kb.bst, _BLADE_CHUNK, out,
        )
        self.time = float(out[0, -1])
        cur = np.full(n, np.nan) if self._circuit is None else self._circuit.step_block(v)
        return FinBlock(
            out[0], v, out[1], out[2], out[3], out[4], out[5], out[6], out[7], out[8], out[9], cur
        )

    def step(self, voltage: float, speed: float = 0.0) -> FinSample:
        """Advance one step ``dt`` with the voltage held.

        Parameters
        ----------
        voltage : float
            V [V] held over the step.
        speed : float
            Forward speed U [m/s] for the blade model.

        Returns
        -------
        FinSample
            The sample at the end of the step.
        """
        v = float(voltage)
        kern = self._kernels()
        if kern is not None:
            return self._step_block_jit(kern, np.array([v]), float(speed)).sample(0)
        x = self._ad @ self._x + self._bd * v
        self._x = x
        self.time += self.dt
        u1, u2 = float(self._u_prev[0]), float(self._u_prev[1])
        y = self._cy @ x + self._dy * v + self._dy1 * (v - u1) + self._dy2 * (v - 2.0 * u1 + u2)
        self._u_prev = np.array([v, u1])
        cur = math.nan if self._circuit is None else self._circuit.step(v)
        if not (self._use_blade and self._bem is not None):
            L = self.design.length
            u, ud = y[0] / L, y[1] / L
            return FinSample(
                self.time,
                v,
                float(y[0]),
                float(y[1]),
                math.atan(u),
                ud / (1.0 + u * u),
                math.nan,
                math.nan,
                math.nan,
                math.nan,
                math.nan,
                current=cur,
            )
        blk = self._finish(np.array([self.time]), np.array([v]), y[:, None], float(speed))
        return dataclasses.replace(blk, current=np.array([cur])).sample(0)

    def step_block(self, voltages: ArrayLike, speed: float = 0.0) -> FinBlock:
        """Advance ``len(voltages)`` steps (vectorised; identical model to :meth:`step`).

        Parameters
        ----------
        voltages : array_like
            Voltage held over each step [V], shape ``(n,)``.
        speed : float
            Forward speed U [m/s].

        Returns
        -------
        FinBlock
            Samples at the end of each step.
        """
        v = np.asarray(voltages, dtype=float).ravel()
        n = v.size
        kern = self._kernels() if n else None
        if kern is not None:
            return self._step_block_jit(kern, v, float(speed))
        ns = self._ad.shape[0]
        xs = np.empty((ns, n))
        x = self._x
        if n < _SHORT:  # short blocks: plain recursion (no block matrices to build)
            ad, bd = self._ad, self._bd
            for i in range(n):
                x = ad @ x + bd * v[i]
                xs[:, i] = x
        else:
            # blocks of up to _BLOCK steps; a shorter input gets matrices of its own length
            # (their cost grows as k^2 and they are rebuilt after every change of the model,
            # e.g. each tick of a frequency sweep)
            kb = min(_BLOCK, n, max(_SHORT, int(math.sqrt(_TOEPLITZ_CELLS / ns))))
            for start in range(0, n, kb):
                u = v[start : start + kb]
                k = u.size
                o, toe = self._block_mats(kb)
                if k < kb:
                    o, toe = o[:, :k], toe[:, :k, :k]
                xb = o @ x
                xb += toe @ u
                xs[:, start : start + k] = xb
                x = xb[:, -1]
        if n:
            self._x = np.ascontiguousarray(x)
        ys = self._cy @ xs
        ys += np.multiply.outer(self._dy, v)
        if n:
            ext = np.concatenate([self._u_prev[::-1], v])  # u_(k-2), u_(k-1), v_0, ...
            d1 = v - ext[1:-1]
            ys += np.multiply.outer(self._dy1, d1)
            ys += np.multiply.outer(self._dy2, d1 - (ext[1:-1] - ext[:-2]))
            self._u_prev = np.array([v[-1], ext[-2]])
        t = np.asarray(self.time + self.dt * np.arange(1, n + 1), dtype=np.float64)
        self.time = float(t[-1]) if n else self.time
        cur = np.full(n, np.nan) if self._circuit is None else self._circuit.step_block(v)
        return dataclasses.replace(self._finish(t, v, ys, float(speed)), current=cur)
