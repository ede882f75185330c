"""Heading and speed control through the two fins' amplitudes (the inner loops of the guidance).

Plant, per tick (ENU yaw ``psi``, FLU yaw rate ``r``; ``u``, ``v`` the surge and sway through the
water, ``x_g = 0``; Fossen's 3-DOF model written out)::

    J   r_dot = (a_u - a_v) u v - N_d(r) + N,      N = l_R T_R - l_L T_L
    M_u u_dot = (m + a_v) v r - X_d(u) + X,        X = T_L + T_R,   T_i = T(a_i, u)
    M_v v_dot = -M_u u r - Y_d(v)

with ``J = I_z + a_r``, ``M_u = m + a_u``, ``M_v = m + a_v``, the fin thrust ``T(a, u)`` of
:class:`~ipmc_fin_ros.guidance.model.ThrustMap` (not monotone in ``a``) and the levers
``l_i = |y_i| + r_T``. The Munk moment ``(a_u - a_v) u v`` (``a_u < a_v``) turns the body further
into any sideslip: without its fins the body is directionally unstable. The loops (derivation and
the gain rules: docs/guidance.md):

* **heading** (outer): ``r_d = sat(k_psi wrap(psi_d - psi), r_lim(u))``, the limit a fraction of
  the largest steady yaw rate at the speed (:meth:`GuidanceModel.max_yaw_rate`);
* **yaw rate** (inner, PI + feedforward, the Munk moment cancelled with the measured sway):
  ``N_d = N_d(r_d) - (a_u - a_v) u v + J (k_r e_r + i_r)``, ``di_r/dt = w_r^2 e_r`` — with the
  cancellation the yaw-rate error obeys ``J e_dot = -(N_d' + J k_r) e - J i_r``, and ``k_r = 2 w_r
  - N_d'(r_d) / J`` (scheduled on the rate) puts both poles at ``w_r``; the integrator supplies
  any steady moment the model does not know (an unequal pair of fins);
* **speed** (PI + feedforward on a reference model): the setpoint passes a first-order reference
  model ``u_ref_dot = w_u (u_d - u_ref)`` (a step setpoint through a PI alone overshoots by some
  13 % because of the PI's zero); ``X_d = X_d(u_ref - u_c) - (m + a_v) v r + M_u (u_ref_dot +
  k_u e_u + i_u)``, ``e_u = u_ref - u`` (over ground; ``u_c`` the current along the body),
  ``di_u/dt = w_u^2 e_u``, ``k_u = 2 w_u - X_d'/M_u`` scheduled on the speed;
* **allocation**: yaw first (``N`` clipped to what the two fins can give), then the surge force
  within what is left; each fin's thrust bounds are the least and largest thrust over the
  amplitudes it can reach this tick; thrusts are converted to amplitudes through the inverse
  thrust map, the solution nearest the fin's present amplitude (gain scheduling on the amplitude
  and the speed); each fin's command may not fall faster than the drive's safe decay rate and
  never below the floor that keeps the drive's phase lock;
* **anti-windup**: back-calculation (Astrom & Hagglund, *Advanced PID Control*, ISA 2006,
  sec. 3.5): each integrator is pulled back by ``(achieved - demanded) / (inertia T_t)`` with the
  tracking time ``T_t = 1 / w``, using what the allocation actually commanded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ipmc_fin_ros.errors import ConfigError
from ipmc_fin_ros.guidance.model import GuidanceModel

SIDES = ("left", "right")


def wrap_pi(a: float) -> float:
    """Wrap an angle to ``[-pi, pi)`` [rad].

    Examples
    --------
    >>> round(wrap_pi(3 * math.pi / 2), 12), round(wrap_pi(-math.pi / 2), 12)
    (-1.570796326795, -1.570796326795)
    """
    return (a + math.pi) % (2.0 * math.pi) - math.pi


#: Loop delay of the graph in ticks, command to measured response: the drive applies the command
#: at the next tick, the plant's wrench (mean over the tick after) reaches the vehicle one tick
#: later, and the odometry of that step is the guidance's input one tick after that.
LOOP_DELAY_TICKS = 3.5


@dataclass(frozen=True)
class Gains:
    """Gains and limits of the heading, yaw-rate and speed loops (SI).

    Attributes
    ----------
    yaw_rate_bandwidth : float
        ``w_r``: natural frequency of the yaw-rate loop [rad/s].
    heading_gain : float
        ``k_psi``: yaw-rate demand per radian of heading error [1/s].
    rate_limit_fraction : float
        ``r_lim(u) / r_max(u)``: the yaw-rate demand's limit as a fraction of the largest steady
        yaw rate at the speed [-].
    speed_bandwidth : float
        ``w_u``: natural frequency of the speed loop [rad/s].
    yaw_rate_limit : float
        ``r_lim`` at the operating speed the gains were designed for (for reports) [rad/s].
    operating_speed : float
        That speed [m/s].
    yaw_rate_damping, speed_damping : float
        Damping ratios of the two loops [-].
    heading_integral, speed_integral : bool
        Integral action on.
    anti_windup : bool
        Back-calculation on (off only to show what it prevents).
    munk_feedforward : bool
        Cancel the Munk moment with the measured sway (off only to show what it does).
    """

    yaw_rate_bandwidth: float
    heading_gain: float
    rate_limit_fraction: float
    speed_bandwidth: float
    yaw_rate_limit: float = 0.0
    operating_speed: float = 0.0
    yaw_rate_damping: float = 1.0
    speed_damping: float = 1.0
    heading_integral: bool = True
    speed_integral: bool = True
    anti_windup: bool = True
    munk_feedforward: bool = True

    def __post_init__(self) -> None:
        """Validate (raises :class:`ConfigError`)."""
        for name in ("yaw_rate_bandwidth", "heading_gain", "rate_limit_fraction",
                     "speed_bandwidth", "yaw_rate_damping", "speed_damping"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(name, f"must be a finite number > 0, got {v!r}")


def design_gains(model: GuidanceModel, tick: float, yaw_rate_bandwidth: float = 0.0,
                 heading_gain: float = 0.0, rate_limit_fraction: float = 0.6,
                 speed_bandwidth: float = 0.0, heading_integral: bool = True,
                 speed_integral: bool = True, anti_windup: bool = True,
                 operating_speed: float | None = None, munk_feedforward: bool = True) -> Gains:
    """Gains from the model (0 for a bandwidth or gain means: the rule below).

    * ``w_r = 1 / (2.5 (tau_a + T_d))``: the yaw-rate loop is kept a factor 2.5 below the actuator's
      lag ``tau_a`` (fin envelope + half a lock-in window) plus the graph's loop delay
      ``T_d = 3.5 ticks``;
    * ``k_psi = w_r / 4`` (the heading loop a factor four slower than the rate loop);
    * ``r_lim(u) = rate_limit_fraction * r_max(u)`` (``r_max``: the largest steady yaw rate at the
      speed, :meth:`GuidanceModel.max_yaw_rate`), which leaves authority for the disturbance, the
      Munk moment's transients and the speed;
    * ``w_u = min(3 / tau_u(u_op), w_r / 5)`` (three times faster than the body's own surge time
      constant at the operating speed, well below the yaw loop).

    Parameters
    ----------
    model : GuidanceModel
        Fins and body.
    tick : float
        The graph's tick [s].
    yaw_rate_bandwidth, heading_gain, speed_bandwidth : float
        Overrides (> 0), or 0 for the rule.
    rate_limit_fraction : float
        ``r_lim / r_max`` (> 0).
    heading_integral, speed_integral, anti_windup, munk_feedforward : bool
        See :class:`Gains`.
    operating_speed : float, optional
        The speed the surge time constant is taken at [m/s] (default 0.6 x the top speed).

    Returns
    -------
    Gains
        The gains.
    """
    if not (math.isfinite(tick) and tick > 0):
        raise ConfigError("step_period", f"must be > 0 s, got {tick!r}")
    if not (math.isfinite(rate_limit_fraction) and rate_limit_fraction > 0):
        raise ConfigError("heading.rate_limit_fraction", "must be > 0")
    u_op = 0.6 * model.max_speed() if operating_speed is None else float(operating_speed)
    lag = model.drive.lag + LOOP_DELAY_TICKS * tick
    w_r = yaw_rate_bandwidth if yaw_rate_bandwidth > 0 else 1.0 / (2.5 * lag)
    k_psi = heading_gain if heading_gain > 0 else w_r / 4.0
    w_u = speed_bandwidth if speed_bandwidth > 0 else min(
        3.0 / model.surge_time_constant(u_op), w_r / 5.0)
    return Gains(yaw_rate_bandwidth=w_r, heading_gain=k_psi,
                 rate_limit_fraction=rate_limit_fraction, speed_bandwidth=w_u,
                 yaw_rate_limit=rate_limit_fraction * model.max_yaw_rate(u_op),
                 operating_speed=u_op, heading_integral=heading_integral,
                 speed_integral=speed_integral, anti_windup=anti_windup,
                 munk_feedforward=munk_feedforward)


def yaw_loop_poles(model: GuidanceModel, gains: Gains, speed: float, tick: float,
                   munk_feedforward: bool | None = None) -> Any:
    """Closed-loop poles of the linearised sway-yaw-heading loop at ``speed`` [m/s] [1/s].

    The body, linearised about straight motion at ``speed`` (``M_v v' = -M_u u r - Y_v v``,
    ``J r' = (a_u - a_v) u v - N_r r + N``, ``psi' = r``), the actuator (the drive's lag
    ``1 / (tau_a s + 1)`` and the graph's ``T_d = 3.5`` ticks as a third-order Pade delay) and the
    controller (``N = J (k_r e + w_r^2 int e) - (a_u - a_v) u v``, ``e = -k_psi psi - r``). The
    derivation of the gain rules (docs/guidance.md) asks for these to have negative real parts
    and some damping.

    Parameters
    ----------
    model : GuidanceModel
        Fins and body.
    gains : Gains
        The loops' gains.
    speed : float
        Surge speed through the water [m/s].
    tick : float
        The graph's tick [s].
    munk_feedforward : bool, optional
        With the Munk cancellation (default: the gains').

    Returns
    -------
    ndarray
        Complex poles.
    """
    import numpy as np
    from scipy.signal import tf2ss

    ff = gains.munk_feedforward if munk_feedforward is None else munk_feedforward
    k_r = max(0.0, 2.0 * gains.yaw_rate_damping * gains.yaw_rate_bandwidth
              - model.yaw_slope(0.0) / model.yaw_inertia)
    j, mu, mv, da = model.yaw_inertia, model.surge_mass, model.sway_mass, model.munk_coefficient
    yv = model.sway_drag(1e-7) / 1e-7
    nr = model.yaw_slope(0.0)
    # actuator: 3rd-order Pade of the delay times the first-order lag
    td = LOOP_DELAY_TICKS * tick
    pade_num = [-(td**3) / 120.0, td**2 / 10.0, -td / 2.0, 1.0]
    pade_den = [td**3 / 120.0, td**2 / 10.0, td / 2.0, 1.0]
    num = np.polymul(pade_num, [1.0])
    den = np.polymul(pade_den, [model.drive.lag, 1.0])
    aa, ba, ca, dd = tf2ss(num, den)
    na = aa.shape[0]
    w2, kp, u = gains.yaw_rate_bandwidth**2, gains.heading_gain, speed
    n = 4 + na                                    # v, r, psi, int e, actuator
    k = np.zeros(n)
    k[0] = -(da * u) if ff else 0.0
    k[1], k[2], k[3] = -j * k_r, -j * k_r * kp, -j * w2
    moment = np.zeros(n)
    moment[4:] = ca[0]
    moment += dd[0, 0] * k
    a = np.zeros((n, n))
    a[0, 0], a[0, 1] = -yv / mv, -mu * u / mv
    a[1, 0], a[1, 1] = da * u / j, -nr / j
    a[1, :] += moment / j
    a[2, 1] = 1.0
    a[3, 1], a[3, 2] = 1.0, kp
    a[4:, 4:] = aa
    a[4:, :] += ba[:, :1] @ k[None, :]
    return np.linalg.eigvals(a)


@dataclass(frozen=True)
class Allocation:
    """The thrusts the allocation chose and what it could not give.

    Attributes
    ----------
    thrust : dict
        Side -> thrust [N].
    surge_force : float
        ``T_L + T_R`` [N].
    yaw_moment : float
        ``l_R T_R - l_L T_L`` [N m] (counter-clockwise).
    yaw_saturated : bool
        The demanded moment was clipped.
    surge_saturated : int
        -1 / +1: the demanded surge force was raised / lowered to fit; 0: given.
    """

    thrust: dict[str, float]
    surge_force: float
    yaw_moment: float
    yaw_saturated: bool
    surge_saturated: int


def allocate(levers: dict[str, float], lo: dict[str, float], hi: dict[str, float],
             surge_force: float, yaw_moment: float) -> Allocation:
    """Split a surge force and a yaw moment between two forward-only fins, yaw first.

    Parameters
    ----------
    levers : dict
        ``left`` / ``right`` -> yaw lever [m].
    lo, hi : dict
        Each fin's thrust bounds [N] (``lo <= hi``).
    surge_force : float
        Demanded ``T_L + T_R`` [N].
    yaw_moment : float
        Demanded ``l_R T_R - l_L T_L`` [N m].

    Returns
    -------
    Allocation
        Thrusts within the bounds: the moment as close as possible to the demand, then the
        surge force as close as possible given that moment.

    Examples
    --------
    >>> a = allocate({"left": 0.05, "right": 0.05}, {"left": 0.0, "right": 0.0},
    ...              {"left": 1e-5, "right": 1e-5}, 1e-6, 2e-7)
    >>> [round(a.thrust[s] * 1e6, 6) for s in ("left", "right")], a.surge_saturated
    ([0.0, 4.0], -1)
    """
    ll, lr = levers["left"], levers["right"]
    n_lo = lr * lo["right"] - ll * hi["left"]
    n_hi = lr * hi["right"] - ll * lo["left"]
    n = min(max(yaw_moment, n_lo), n_hi)
    # T_R = (n + ll T_L) / lr; T_L range keeping both fins in bounds
    tl_lo = max(lo["left"], (lr * lo["right"] - n) / ll)
    tl_hi = min(hi["left"], (lr * hi["right"] - n) / ll)
    if tl_hi < tl_lo:                       # rounding at a corner
        tl_hi = tl_lo
    k = 1.0 + ll / lr
    x_lo, x_hi = k * tl_lo + n / lr, k * tl_hi + n / lr
    x = min(max(surge_force, x_lo), x_hi)
    tl = min(max((x - n / lr) / k, tl_lo), tl_hi)
    tr = (n + ll * tl) / lr
    tr = min(max(tr, lo["right"]), hi["right"])
    sat = 0
    tol = 1e-9 * max(abs(x_hi), abs(x_lo), 1e-30)
    if surge_force < x_lo - tol:
        sat = -1
    elif surge_force > x_hi + tol:
        sat = 1
    ntol = 1e-9 * max(abs(n_hi), abs(n_lo), 1e-30)
    return Allocation(thrust={"left": tl, "right": tr}, surge_force=tl + tr,
                      yaw_moment=lr * tr - ll * tl,
                      yaw_saturated=yaw_moment < n_lo - ntol or yaw_moment > n_hi + ntol,
                      surge_saturated=sat)


@dataclass
class ControlOutput:
    """One tick of the inner loops (SI; for the commands and the diagnostics).

    Attributes
    ----------
    amplitude : dict
        Side -> commanded flapping amplitude [rad].
    yaw_rate_setpoint, heading_error, yaw_rate_error, speed_error : float
        [rad/s], [rad], [rad/s], [m/s].
    yaw_moment_demand, yaw_moment : float
        Demanded and allocated yaw moment [N m].
    surge_force_demand, surge_force : float
        Demanded and allocated surge force [N].
    yaw_saturated : bool
        The moment was clipped at what the fins can give.
    surge_saturated : int
        -1 (more surge force than asked: needed to turn), +1 (less than asked), 0.
    rate_limited : bool
        The yaw-rate demand was at ``r_lim``.
    yaw_rate_limit : float
        ``r_lim`` at this tick's speed [rad/s].
    """

    amplitude: dict[str, float] = field(default_factory=dict)
    yaw_rate_setpoint: float = 0.0
    heading_error: float = 0.0
    yaw_rate_error: float = 0.0
    speed_error: float = 0.0
    yaw_moment_demand: float = 0.0
    yaw_moment: float = 0.0
    surge_force_demand: float = 0.0
    surge_force: float = 0.0
    yaw_saturated: bool = False
    surge_saturated: int = 0
    rate_limited: bool = False
    yaw_rate_limit: float = 0.0


class FinController:
    """Heading, yaw-rate and speed loops with the allocation (see the module docstring).

    Parameters
    ----------
    model : GuidanceModel
        Fins and body.
    gains : Gains
        Loop gains.
    """

    def __init__(self, model: GuidanceModel, gains: Gains) -> None:
        self.model = model
        self.gains = gains
        self._j = model.yaw_inertia
        self._kir = gains.yaw_rate_bandwidth**2
        self._kiu = gains.speed_bandwidth**2
        self.reset()

    def reset(self) -> None:
        """Forget the integrators and the last amplitudes (they restart from the floor)."""
        self.yaw_integral = 0.0
        self.speed_integral = 0.0
        self.speed_reference = math.nan
        self.amplitude = {s: self.model.amplitude_floor for s in SIDES}
        self.last = ControlOutput(amplitude=dict(self.amplitude))

    def proportional_gains(self, yaw_rate: float = 0.0, speed: float | None = None
                           ) -> tuple[float, float]:
        """``(k_r [1/s], k_u [1/s])`` scheduled at a yaw rate [rad/s] and a speed [m/s].

        ``k_r = 2 zeta w_r - N_d'(r) / J`` and ``k_u = 2 zeta w_u - X_d'(u) / M_u`` (clipped at 0
        where the body's own damping is faster): with the feedforward, both loops' linearised
        poles sit at their bandwidth whatever the operating point.
        """
        m, g = self.model, self.gains
        u = g.operating_speed if speed is None else speed
        k_r = max(0.0, 2.0 * g.yaw_rate_damping * g.yaw_rate_bandwidth
                  - m.yaw_slope(yaw_rate) / self._j)
        k_u = max(0.0, 2.0 * g.speed_damping * g.speed_bandwidth
                  - m.surge_slope(max(u, 0.0)) / m.surge_mass)
        return k_r, k_u

    def hold(self, dt: float) -> ControlOutput:
        """Both fins down to the floor at the safe decay rate; the integrators are kept.

        Parameters
        ----------
        dt : float
            Tick [s].

        Returns
        -------
        ControlOutput
            The amplitudes (no demand).
        """
        m = self.model
        decay = math.exp(-m.drive.decay_rate * dt) if dt > 0 else 1.0
        self.amplitude = {s: max(m.amplitude_floor, min(self.amplitude[s] * decay,
                                                        m.amplitude_cap)) for s in SIDES}
        self.last = ControlOutput(amplitude=dict(self.amplitude))
        return self.last

    def update(self, dt: float, heading_error: float, yaw_rate: float, speed: float,
               speed_setpoint: float, water_surge: float | None = None,
               water_sway: float = 0.0) -> ControlOutput:
        """One tick: amplitudes for a heading error, the measured yaw rate and velocities.

        Parameters
        ----------
        dt : float
            Tick [s] (0: no integration, no decay limit).
        heading_error : float
            ``wrap(psi_d - psi)`` [rad].
        yaw_rate : float
            Measured yaw rate (counter-clockwise) [rad/s].
        speed : float
            Measured surge speed over ground [m/s] (the speed loop's).
        speed_setpoint : float
            Surge speed setpoint over ground [m/s] (< 0: backwards over ground, which in still
            water is the fins' least thrust and in a current from ahead a slower swim).
        water_surge, water_sway : float
            Surge and sway through the water [m/s] (FLU): the fins' free stream, the drag, the
            Munk moment. Default: ``speed`` and 0 (still water, no sideslip known).

        Returns
        -------
        ControlOutput
            Commanded amplitudes and the loop figures.
        """
        m, g = self.model, self.gains
        u_r = speed if water_surge is None else water_surge
        v_r = water_sway
        u_c = speed - u_r                         # the current along the body axis
        col = m.thrust_map.at_speed(max(u_r, 0.0))
        # heading -> yaw rate, limited to what a steady turn at this speed allows
        r_lim = g.rate_limit_fraction * m.max_yaw_rate(max(u_r, 0.0))
        r_raw = g.heading_gain * heading_error
        r_d = min(max(r_raw, -r_lim), r_lim)
        e_r = r_d - yaw_rate
        k_r, _ = self.proportional_gains(r_d)
        munk = m.munk_coefficient * u_r * v_r if g.munk_feedforward else 0.0
        n_d = m.yaw_damping(r_d) - munk + self._j * (k_r * e_r + self.yaw_integral)
        # speed: reference model, then PI + feedforward on it
        if not math.isfinite(self.speed_reference):
            self.speed_reference = max(speed, 0.0)
        u_ref = self.speed_reference
        du_ref = g.speed_bandwidth * (speed_setpoint - u_ref)
        e_u = u_ref - speed
        _, k_u = self.proportional_gains(r_d, u_ref - u_c)
        coriolis = m.sway_mass * v_r * yaw_rate if g.munk_feedforward else 0.0
        x_d = (m.surge_drag(u_ref - u_c) - coriolis
               + m.surge_mass * (du_ref + k_u * e_u + self.speed_integral))
        # allocation over what the fins give at this speed (floor to cap), then the amplitudes:
        # the solution nearest each fin's present amplitude, which may not fall faster than the
        # drive's safe decay rate (it gets there over the next ticks)
        t_lo, t_hi = col.bounds(m.amplitude_floor, m.amplitude_cap)
        lo = {s: t_lo for s in SIDES}
        hi = {s: t_hi for s in SIDES}
        alloc = allocate(m.levers, lo, hi, x_d, n_d)
        decay = math.exp(-m.drive.decay_rate * dt) if dt > 0 else 0.0
        amps = {}
        for s in SIDES:
            target = col.amplitude_for(alloc.thrust[s], m.amplitude_floor, m.amplitude_cap,
                                       self.amplitude[s])
            amps[s] = min(max(target, self.amplitude[s] * decay, m.amplitude_floor),
                          m.amplitude_cap)
        # what the commands give (the decay limit may hold a fin above its target)
        thrust = {s: col.thrust(amps[s]) for s in SIDES}
        n_got = m.levers["right"] * thrust["right"] - m.levers["left"] * thrust["left"]
        x_got = thrust["left"] + thrust["right"]
        # integrators (back-calculation with what the commands give)
        if dt > 0:
            if g.heading_integral:
                aw = (n_got - n_d) / (self._j / g.yaw_rate_bandwidth) if g.anti_windup else 0.0
                self.yaw_integral += dt * (self._kir * e_r + aw)
            if g.speed_integral:
                aw = (x_got - x_d) / (m.surge_mass / g.speed_bandwidth) if g.anti_windup else 0.0
                self.speed_integral += dt * (self._kiu * e_u + aw)
            self.speed_reference = u_ref + dt * du_ref
        self.amplitude = amps
        self.last = ControlOutput(
            amplitude=dict(amps), yaw_rate_setpoint=r_d, heading_error=heading_error,
            yaw_rate_error=e_r, speed_error=e_u, yaw_moment_demand=n_d,
            yaw_moment=n_got, surge_force_demand=x_d, surge_force=x_got,
            yaw_saturated=alloc.yaw_saturated, surge_saturated=alloc.surge_saturated,
            rate_limited=abs(r_raw) > r_lim, yaw_rate_limit=r_lim)
        return self.last


__all__ = ["LOOP_DELAY_TICKS", "SIDES", "Allocation", "ControlOutput", "FinController", "Gains",
           "allocate", "design_gains", "wrap_pi", "yaw_loop_poles"]
