"""Compiled (numba) kernels of the time-domain fin simulator: one fin, one block, one core.

Imported only through :mod:`ipmc_fin_ros.physics._kernels` (which decides whether numba is used
at all), never by ``import ipmc_fin_ros.physics``. Each kernel transcribes a numpy reference that
stays the specification (and the path of ``FinSimulator(jit=False)``, of ``IPMC_FIN_NO_JIT=1``
and of every batch computation):

* :func:`blade_block` -- :meth:`ipmc_fin_ros.physics.blade.BladeElementModel._core` for one
  signal (B = 1, scalar speed and frequency), with the options the simulator uses
  (``added_mass_rate="difference"``; per-element output, lateral force and pitch output not
  computed), and :func:`ipmc_fin_ros.physics.blade.pitch_kinematics`;
* :func:`sim_block` -- :meth:`ipmc_fin_ros.physics.simulator.FinSimulator.step_block`: the ZOH
  state recursion, the output map, the flap angle of the tip
  (:func:`~ipmc_fin_ros.physics.blade.flap_angle_from_tip`), the span kinematics, then
  :func:`blade_block` over chunks of the reference's size, in one call.

The arithmetic keeps the reference's operations and their association, so the results agree
with numpy to rounding (tested to 1e-12 of each signal's scale, ~1e-13 seen); they are not
bit-identical: the state is advanced by the step recursion where the reference uses block
Toeplitz maps, dot products are summed in a fixed order where BLAS uses its own (with FMA),
``hypot`` is ``sqrt(x^2 + y^2)`` and ``atan2``, ``sin``, ``cos``, ``exp`` come from
:mod:`._kernels_math` (within 2 ulp) where numpy uses its SIMD libm. Decisions (Wagner restarts,
lift signs) are taken on the same per-element quantities as the reference.
``njit(cache=..., error_model="numpy")``: IEEE division, no ``fastmath``, no ``parallel``.

Buffers
-------
``bp`` (float64): ``[U, f_ref, theta0, cos(chi), sin(chi), xi_c c, 1/c, k, m_a, I_a, c, L,
coefficient parameters (8), pitch gain theta0 / phi_ref]`` (``L`` the blade's span, for the
thrust-radius clip; the gain used by the proportional pitch law). ``bf`` (int64): ``[wagner,
circulatory, added_mass, impulse form, (difference rate: always 1), flow reset, wagner on drag,
pitch power, coefficient kind (0 sinusoidal, 1 flat plate), modal kinematics, blade on, pitch law
(0 fixed, 1 proportional)]``. ``bst`` (float64, the Wagner state, updated in place): ``[has_state,
t_prev, phi_dot_prev, has_stroke_velocity, has_impulse, pitch_rate_prev, s (N), |V| (N),
v_s (N), impulse_x (N), impulse_s (N)]``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ipmc_fin_ros.physics import _kernels
from ipmc_fin_ros.physics._kernels_math import katan2q, kcos, kexp, ksin, ksincos

# indices into bp
_U, _F, _TH0, _CP, _SP, _XC, _INVC, _K, _MA, _IA, _CHORD, _LS, _C0 = range(13)
_PGAIN = _C0 + 8
# indices into bf
(
    _WAGNER,
    _CIRC,
    _ADDED,
    _IMPULSE,
    _DIFF,
    _FLOW,
    _WDRAG,
    _PPOWER,
    _CKIND,
    _MODAL,
    _BLADE,
    _PLAW,
) = range(12)
_ST0 = 6  # start of the per-element arrays in bst
_RATE_EPS2 = 1.0e-12 * 1.0e-12  # blade._RATE_EPS ** 2, as the reference computes it


# IEEE division (no ZeroDivisionError checks, so the element loops vectorise); the on-disk
# cache unless the loader found no writable cache directory (then: compiled in every process)
_CACHE = _kernels.CACHE


@njit(inline="always", error_model="numpy")
def _sign(x: float) -> float:
    """``np.sign``: -1, 0 (signed), +1, NaN."""
    r = 1.0 if x > 0.0 else x * 0.0
    return -1.0 if x < 0.0 else r  # x * 0.0: +-0 for +-0, NaN for NaN


@njit(cache=_CACHE, error_model="numpy")
def blade_block(
    t: np.ndarray,
    phi: np.ndarray,
    pd: np.ndarray,
    pdd: np.ndarray,
    vel: np.ndarray,
    accel: np.ndarray,
    slope: np.ndarray,
    slope_rate: np.ndarray,
    r: np.ndarray,
    bp: np.ndarray,
    bf: np.ndarray,
    bst: np.ndarray,
    out: np.ndarray,
    row0: int,
) -> None:
    """Blade forces of one block (see the module docstring); ``bst`` is advanced in place.

    ``vel, accel, slope, slope_rate``: (T, N) span kinematics when ``bf[modal]`` (else unused).
    Writes ``thrust, lift, power, thrust_radius, thrust_moment`` into ``out[row0:row0 + 5]``.

    Per sample, the elements go through short loops without calls or early exits (kinematics,
    Wagner, coefficients, forces) that the compiler vectorises, then one sequential loop sums
    them in element order.
    """
    T = t.shape[0]
    n = r.shape[0]
    U = bp[_U]
    f = bp[_F]
    amp = bp[_TH0]
    cph = bp[_CP]
    sph = bp[_SP]
    pgain = bp[_PGAIN]
    proportional = bf[_PLAW] != 0
    xc = bp[_XC]
    inv_c = bp[_INVC]
    kk = bp[_K]
    ma = bp[_MA]
    ia = bp[_IA]
    chord = bp[_CHORD]
    length = bp[_LS]
    l0, l1, l2, l3 = bp[_C0], bp[_C0 + 1], bp[_C0 + 2], bp[_C0 + 3]
    d0, d1, d2, d3 = bp[_C0 + 4], bp[_C0 + 5], bp[_C0 + 6], bp[_C0 + 7]
    # flat plate: k1, k2, a_s, a_ds, da, cd0, cd90
    fk1, fk2, fas_, fads, fda, fcd0, fcd90 = l0, l1, l2, l3, d0, d1, d2
    inv_da = 1.0 / fda if fda != 0.0 else 0.0
    wagner = bf[_WAGNER] != 0
    circulatory = bf[_CIRC] != 0
    added = bf[_ADDED] != 0
    impulse = bf[_IMPULSE] != 0
    flow = bf[_FLOW] != 0
    wdrag = bf[_WDRAG] != 0
    ppower = bf[_PPOWER] != 0
    sinusoidal = bf[_CKIND] == 0
    modal = bf[_MODAL] != 0
    # added mass: the impulse form as the backward difference of the sampled impulse (v2, what
    # the simulator uses), or v1's leading-edge form; the analytic-rate impulse form of
    # ``forces(added_mass_rate="analytic")`` is not used in the time domain and not compiled
    am_diff = added and impulse
    am_le = added and not impulse
    circ_pp = circulatory and ppower and xc != 0.0
    use_xc = xc != 0.0

    has_state = bst[0] != 0.0
    t_prev = bst[1] if has_state else t[0]
    pd_prev = bst[2] if has_state else pd[0]
    has_vs = has_state and bst[3] != 0.0
    has_am = has_state and bst[4] != 0.0
    s_arr = bst[_ST0 : _ST0 + n]
    v_arr = bst[_ST0 + n : _ST0 + 2 * n]
    vs_arr = bst[_ST0 + 2 * n : _ST0 + 3 * n]
    px_arr = bst[_ST0 + 3 * n : _ST0 + 4 * n]
    ps_arr = bst[_ST0 + 4 * n : _ST0 + 5 * n]

    # per-element scratch (one row each): carried values and this sample's terms
    w = np.zeros((24, n))
    VPREV, VSPREV, PXP, PSP, CUM, OFF = w[0], w[1], w[2], w[3], w[4], w[5]
    VS, AC, CPS, VX, VNLE, VN, VCS, VV = w[6], w[7], w[8], w[9], w[10], w[11], w[12], w[13]
    PHW, CLA, CDA, FX, FS, FN, FAN, SVV, SAM, INC = (
        w[14], w[15], w[16], w[17], w[18], w[19], w[20], w[21], w[22], w[23])
    for e in range(n):
        OFF[e] = s_arr[e] if has_state else 0.0
        PHW[e] = 1.0
        if has_state:
            VPREV[e] = v_arr[e]
        if has_vs:
            VSPREV[e] = vs_arr[e]
        if has_am:
            PXP[e] = px_arr[e]
            PSP[e] = ps_arr[e]
    thd_prev = bst[5] if has_am else 0.0
    w_ref = 2.0 * math.pi * f
    wpos = w_ref > 0.0
    # proportional pitch law: theta = k (-phi_dot cos(chi) / w + phi sin(chi)); none if w <= 0
    kp = pgain if wpos else 0.0
    ci = cph * (1.0 / w_ref if wpos else 0.0)
    u2 = abs(U) * abs(U)
    half_c = 0.5 * chord
    nia = n * ia

    for k in range(T):
        # ---- pitch kinematics of the sample (pitch_kinematics)
        a_ = pd[k]
        ad = pdd[k]
        if proportional:
            theta = kp * (-a_ * ci + phi[k] * sph)
            thd = kp * (-ad * ci + a_ * sph)
        else:
            b_ = w_ref * phi[k]
            m2 = a_ * a_ + b_ * b_
            inv_m2 = 1.0 / m2 if m2 > _RATE_EPS2 else 0.0
            inv_m = math.sqrt(inv_m2)
            s_ = -a_ * inv_m
            c_ = b_ * inv_m
            th1 = (w_ref * a_ * a_ - ad * b_) * inv_m2
            sin_p = s_ * cph + c_ * sph
            cos_p = c_ * cph - s_ * sph
            theta = amp * sin_p
            thd = amp * cos_p * th1
        ct = math.cos(theta)
        st = math.sin(theta)
        cphi = 0.0 if modal else math.cos(phi[k])
        dtp = t[k] - (t_prev if k == 0 else t[k - 1])
        dtc = dtp * inv_c  # 0.5 (trapezoid) * 2/c * dt
        two_dtc = 2.0 * dtc
        inv = 1.0 / dtp if dtp > 0.0 else 0.0
        pdp = pd_prev if k == 0 else pd[k - 1]
        rev_stroke = (pd[k] >= 0.0) != (pdp >= 0.0)
        frac_stroke = pdp / (pdp - pd[k]) if rev_stroke else 0.0
        xcthd = xc * thd
        xcthd_s = xcthd * st
        xcthd_c = xcthd * ct
        vcx = U + xcthd_s if use_xc else U
        uct = U * ct
        ust = U * st
        uctthd = U * (ct * thd)
        stthd = st * thd
        pdk = pd[k]
        pddk = pdd[k]

        # ---- stroke kinematics of the elements
        if modal:
            for e in range(n):
                sl = slope[k, e]
                cpsi = 1.0 / math.sqrt(1.0 + sl * sl)
                spsi = sl * cpsi
                ve = vel[k, e]
                VS[e] = ve * cpsi
                AC[e] = accel[k, e] * cpsi - ve * spsi * slope_rate[k, e] * cpsi * cpsi
                CPS[e] = cpsi
        else:
            for e in range(n):
                VS[e] = pdk * r[e]
                AC[e] = pddk * r[e]
        for e in range(n):
            vs = VS[e]
            vx = uct - vs * st
            vn_le = ust + vs * ct
            vn = vn_le + xcthd if use_xc else vn_le
            VX[e] = vx
            VNLE[e] = vn_le
            VN[e] = vn
            VCS[e] = vs + xcthd_c if use_xc else vs
            VV[e] = math.sqrt(vx * vx + vn * vn)  # np.hypot to 1 ulp
        if k == 0:
            for e in range(n):
                if not has_state:
                    VPREV[e] = VV[e]
                if not has_vs:
                    VSPREV[e] = VS[e]

        # ---- Wagner: distance since the last restart, restart where the flow reverses
        if wagner:
            if flow:
                for e in range(n):
                    V = VV[e]
                    vs = VS[e]
                    vso = VSPREV[e]
                    c = CUM[e] + (V + VPREV[e]) * dtc
                    CUM[e] = c
                    q = AC[e] / w_ref
                    big = (vs * vs + q * q > u2) or not wpos
                    rev = ((vs >= 0.0) != (vso >= 0.0)) and big
                    frac = vso / (vso - vs)
                    o = (1.0 - frac) * two_dtc * V - c
                    OFF[e] = o if rev else OFF[e]
                    SAM[e] = c + OFF[e]
            else:
                o_fac = (1.0 - frac_stroke) * two_dtc
                for e in range(n):
                    V = VV[e]
                    c = CUM[e] + (V + VPREV[e]) * dtc
                    CUM[e] = c
                    o = o_fac * V - c
                    OFF[e] = o if rev_stroke else OFF[e]
                    SAM[e] = c + OFF[e]
            for e in range(n):
                sw = SAM[e]
                PHW[e] = 1.0 - 0.165 * kexp(-0.0455 * sw) - 0.335 * kexp(-0.3 * sw)
            if k == T - 1:
                for e in range(n):
                    s_arr[e] = SAM[e]
        for e in range(n):
            VPREV[e] = VV[e]
            VSPREV[e] = VS[e]

        # ---- force coefficients at the incidence (coefficients.py, same operation order)
        if circulatory:
            for e in range(n):  # (a loop of its own: less register pressure, ~15 % faster)
                INC[e] = katan2q(abs(VN[e]), abs(VX[e]))
            if sinusoidal:
                for e in range(n):
                    aa = INC[e]
                    cl = ksin(l2 * aa - l3)
                    cl *= l1
                    cl += l0
                    cd = kcos(d2 * aa - d3)
                    cd *= -d1
                    cd += d0
                    CLA[e] = cl
                    CDA[e] = cd
            else:
                for e in range(n):
                    aa = INC[e]
                    sa, ca = ksincos(aa)
                    post = fcd90 * sa * ca
                    att = fk1 * min(aa, fas_) + fk2 * max(aa - fas_, 0.0)
                    xx = max(aa - fads, 0.0)
                    xx *= inv_da
                    wt = kexp(-(xx * xx))
                    CLA[e] = post + wt * (att - post)
                    CDA[e] = fcd0 + fcd90 * sa * sa

        # ---- forces per element: circulatory
        for e in range(n):
            vx = VX[e]
            fx = 0.0
            fs = 0.0
            if circulatory:
                vn = VN[e]
                vcs = VCS[e]
                cl = CLA[e] * _sign(vx * vn)
                kv = VV[e] * -kk
                P = CDA[e] * kv
                Q = cl * kv
                if wagner:
                    Q *= PHW[e]
                    if wdrag:
                        P *= PHW[e]
                fx = P * vcx - Q * vcs
                fs = P * vcs + Q * vcx
                FN[e] = fx * st + fs * ct
            FX[e] = fx
            FS[e] = fs
        for e in range(n):  # added mass (a loop of its own, as above)
            vx = VX[e]
            vs = VS[e]
            fx = FX[e]
            fs = FS[e]
            if am_diff:
                vnm = VNLE[e] + half_c * thd
                pxk = ma * vnm * st
                psk = ma * vnm * ct
                p0x = PXP[e] if (k > 0 or has_am) else pxk
                p0s = PSP[e] if (k > 0 or has_am) else psk
                fax = (pxk - p0x) * -inv
                fas = (psk - p0s) * -inv
                fx += fax
                fs += fas
                PXP[e] = pxk
                PSP[e] = psk
                FAN[e] = fax * st + fas * ct
                SVV[e] = vx * vnm
            elif am_le:
                dvn = uctthd + AC[e] * ct - vs * stthd
                fa = dvn * -ma
                fx += fa * st
                fs += fa * ct
            FX[e] = fx
            FS[e] = fs

        # ---- sums over the span, in element order
        fx_sum = 0.0
        frx_sum = 0.0
        lift = 0.0
        fs_sum = 0.0
        pw = 0.0
        fn_sum = 0.0
        fan_sum = 0.0
        svv = 0.0
        for e in range(n):
            fx = FX[e]
            fs = FS[e]
            fx_sum += fx
            frx_sum += r[e] * fx
            if modal:
                lift += fs * CPS[e]
            else:
                fs_sum += fs
            pw += fs * VS[e]
            if circ_pp:
                fn_sum += FN[e]
            if am_diff:
                fan_sum += FAN[e]
                svv += SVV[e]
        pitch_pw = 0.0
        if circ_pp:
            pitch_pw -= xc * thd * fn_sum
        if am_diff:
            dth = thd - (thd_prev if (k > 0 or has_am) else thd)
            if ppower:
                pitch_pw += thd * (-half_c * fan_sum + nia * (dth * inv) - ma * svv)
        thd_prev = thd
        if not modal:
            lift = cphi * fs_sum
        power = -pw
        if ppower:
            power = power + pitch_pw
        out[row0, k] = fx_sum
        out[row0 + 1, k] = lift
        out[row0 + 2, k] = power
        if fx_sum != 0.0:
            rad = frx_sum / fx_sum
            rad = 0.0 if rad < 0.0 else rad
            rad = length if rad > length else rad
        else:
            rad = 0.5 * length
        out[row0 + 3, k] = rad
        out[row0 + 4, k] = frx_sum

    # ---- carry-over
    bst[0] = 1.0
    bst[1] = t[T - 1]
    bst[2] = pd[T - 1]
    bst[3] = 1.0
    for e in range(n):
        v_arr[e] = VPREV[e]
        vs_arr[e] = VSPREV[e]
        if not wagner:
            s_arr[e] = 0.0
    if am_diff:
        bst[4] = 1.0
        bst[5] = thd_prev
        for e in range(n):
            px_arr[e] = PXP[e]
            ps_arr[e] = PSP[e]
    else:
        bst[4] = 0.0


@njit(cache=_CACHE, error_model="numpy")
def sim_block(
    v: np.ndarray,
    time0: float,
    dt: float,
    adt: np.ndarray,
    bd: np.ndarray,
    cyt: np.ndarray,
    dys: np.ndarray,
    x: np.ndarray,
    u_prev: np.ndarray,
    length: float,
    ew: np.ndarray,
    es: np.ndarray,
    r: np.ndarray,
    bp: np.ndarray,
    bf: np.ndarray,
    bst: np.ndarray,
    chunk: int,
    out: np.ndarray,
) -> None:
    """One ``FinSimulator.step_block`` of ``len(v)`` steps (see the module docstring).

    ``adt = Ad^T``, ``cyt = C_y^T`` (the simulator's output map, transposed: (states, outputs)),
    ``dys = [d_y, d_y1, d_y2]`` (3, outputs): ``x_(k+1) = Ad x_k + Bd u_k`` and ``y_k = C_y x_k +
    d_y u_k + d_y1 (u_k - u_(k-1)) + d_y2 (u_k - 2 u_(k-1) + u_(k-2))`` (each dot product summed
    in state order). ``x`` (the structural state) and ``u_prev`` (``[u_(k-1), u_(k-2)]``) are
    advanced in place, ``bst`` too. ``out`` (10, n): time, tip deflection, tip velocity, flapping
    angle and rate, thrust, lift, power, thrust radius, thrust moment (forces NaN without the
    blade). ``ew, es`` (generalised coordinates, elements): the span maps (modal kinematics).
    """
    n = v.shape[0]
    ns = x.shape[0]
    ny = cyt.shape[1]
    modal = bf[_MODAL] != 0
    blade = bf[_BLADE] != 0
    ys = np.empty((n, ny))  # row k: the outputs of sample k
    xn = np.empty(ns)
    yk = np.empty(ny)
    u1 = u_prev[0]
    u2 = u_prev[1]
    for k in range(n):
        vk = v[k]
        for i in range(ns):
            xn[i] = 0.0
        for j in range(ns):
            xj = x[j]
            for i in range(ns):
                xn[i] += adt[j, i] * xj
        for i in range(ns):
            x[i] = xn[i] + bd[i] * vk
        d1 = vk - u1
        d2 = d1 - (u1 - u2)
        for q in range(ny):
            yk[q] = 0.0
        for j in range(ns):
            xj = x[j]
            for q in range(ny):
                yk[q] += cyt[j, q] * xj
        for q in range(ny):
            ys[k, q] = yk[q] + dys[0, q] * vk + dys[1, q] * d1 + dys[2, q] * d2
        u2 = u1
        u1 = vk
        out[0, k] = time0 + dt * float(k + 1)
    if n:
        u_prev[0] = u1
        u_prev[1] = u2
    phi = np.empty(n)
    pd = np.empty(n)
    pdd = np.empty(n)
    for k in range(n):
        u_ = ys[k, 0] / length
        v1 = ys[k, 1] / length
        v2 = ys[k, 2] / length
        g = 1.0 / (1.0 + u_ * u_)
        g1 = -2.0 * u_ * v1 * g * g
        phi[k] = math.atan(u_)
        pd[k] = v1 * g
        pdd[k] = v2 * g + v1 * g1
        out[1, k] = ys[k, 0]
        out[2, k] = ys[k, 1]
        out[3, k] = phi[k]
        out[4, k] = pd[k]
    if not blade:
        for q in range(5, 10):
            for k in range(n):
                out[q, k] = np.nan
        return
    nel = r.shape[0]
    if modal:
        # w_t, w_tt, w', w'_t at the elements: g1 E_w, g2 E_w, g0 E_s, g1 E_s (coordinate order)
        m1 = ew.shape[0]
        vel = np.zeros((n, nel))
        accel = np.zeros((n, nel))
        slope = np.zeros((n, nel))
        srate = np.zeros((n, nel))
        for k in range(n):
            for m in range(m1):
                g0 = ys[k, 4 + m]
                g1_ = ys[k, 4 + m1 + m]
                g2_ = ys[k, 4 + 2 * m1 + m]
                for e in range(nel):
                    vel[k, e] += g1_ * ew[m, e]
                    accel[k, e] += g2_ * ew[m, e]
                    slope[k, e] += g0 * es[m, e]
                    srate[k, e] += g1_ * es[m, e]
    else:
        vel = np.empty((0, 0))
        accel = vel
        slope = vel
        srate = vel
    tt = out[0]
    for a in range(0, n, chunk):
        b = min(n, a + chunk)
        if modal:
            blade_block(tt[a:b], phi[a:b], pd[a:b], pdd[a:b], vel[a:b], accel[a:b], slope[a:b],
                        srate[a:b], r, bp, bf, bst, out[:, a:b], 5)
        else:
            blade_block(tt[a:b], phi[a:b], pd[a:b], pdd[a:b], vel, accel, slope, srate, r, bp,
                        bf, bst, out[:, a:b], 5)
