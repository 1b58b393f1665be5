"""The compiled closed loop (numba): plant with its actuator chain, reference model, setpoint and
the controller laws with their stages, in the step order of control/loop.py.

Every function here is the float arithmetic of its Python reference, operation for operation and in
the same order (models/plant.py, models/reference.py, control/pid.py, control/adaptive.py,
control/dsac.py, control/asc.py, control/sac.py, control/stages.py, robust/gyro_bias.py,
robust/ppf.py, robust/dob.py, robust/deadzone_inverse.py, fractional/_memory.py), so the two paths
fly the same trajectory (test/test_compiled.py). Within 1e-9 where numpy computes otherwise: the
SOE and short-memory sums (FO-DSAC, the fractional and variable DOB) and SAC's gain products in
another order, np.tanh of the dead-zone inverse (numpy's vectorised tanh, not libm's) and scipy's
rgamma of the variable-order DOB (1 / math.gamma here). The numbers come in as packed namedtuples
of arrays built from the Python objects themselves (simulation/compiled.py); a parameter new to a
law is one more field there and one more read here.

Diagnostics are written per step into one row, in the order of the controller's keys: the law's,
saturation and command, the stages' (control/base.py, Controller._keys), the fault counter and
flag.
"""
import math

import numpy as np
from numba import njit

TWO_PI = 2.0 * math.pi

# law codes
PID, ADAPTIVE = 0, 1
# adaptive variants
DSAC, ASC, SAC = 0, 1, 2
# integrators of K_I
TRAPEZOID, SOE = 0, 1
# dead-zone inverse modes (compiled.py DZ_*)
DZ_FIXED, DZ_ADAPTIVE = 1, 2


# ---- setpoint (simulation/scenario.py AxisSetpoint) ------------------------------------------
@njit(cache=True, error_model='numpy')
def setpoint_axis(kind, f, times, values, nt, t):
    if kind == 0:
        return f[0]
    if kind == 1:
        return f[4] + f[1] * math.sin(f[2] * t + f[3])
    out = 0.0
    for i in range(nt):
        if t + 1e-12 >= times[i]:
            out = values[i]
        else:
            break
    return out


# ---- plant (models/plant.py) -------------------------------------------------------------------
@njit(cache=True, error_model='numpy')
def _body(J, Ji, p, q, r, phi, theta, tx, ty, tz):
    h0 = J[0] * p + J[1] * q + J[2] * r
    h1 = J[3] * p + J[4] * q + J[5] * r
    h2 = J[6] * p + J[7] * q + J[8] * r
    mx = tx - (q * h2 - r * h1)
    my = ty - (r * h0 - p * h2)
    mz = tz - (p * h1 - q * h0)
    sp, cp, ct = math.sin(phi), math.cos(phi), math.cos(theta)
    a = sp * q + cp * r
    return (Ji[0] * mx + Ji[1] * my + Ji[2] * mz, Ji[3] * mx + Ji[4] * my + Ji[5] * mz,
            Ji[6] * mx + Ji[7] * my + Ji[8] * mz,
            p + a * (math.sin(theta) / ct), cp * q - sp * r, a / ct)


@njit(cache=True, error_model='numpy', inline='always')
def _disturbance(P, t, t_mid, out):
    """Sum of the disturbances at t (pulses at t_mid) into out[0:3]."""
    out[0] = 0.0
    out[1] = 0.0
    out[2] = 0.0
    for i in range(P.dist_kind.shape[0]):
        kind = P.dist_kind[i]
        v = P.dist_vec[i]
        if kind == 0:                                   # constant
            a, b, c = v[0], v[1], v[2]
        elif kind == 1:                                 # sine
            s = math.sin(P.dist_omega[i] * t + P.dist_phase[i])
            a, b, c = v[0] * s, v[1] * s, v[2] * s
        else:                                           # pulse
            if P.dist_t0[i] <= t_mid < P.dist_t0[i] + P.dist_dur[i]:
                a, b, c = v[0], v[1], v[2]
            else:
                a, b, c = 0.0, 0.0, 0.0
        out[0] += a
        out[1] += b
        out[2] += c


@njit(cache=True, error_model='numpy')
def _full(J, Ji, R, m, up, down, p, q, r, phi, theta, w0, w1, w2, w3, d):
    """The body with the torque of the rotor speeds, plus the motor lag of each rotor."""
    s0, s1, s2, s3 = w0 * w0, w1 * w1, w2 * w2, w3 * w3
    b = _body(J, Ji, p, q, r, phi, theta,
              R[0, 0] * s0 + R[0, 1] * s1 + R[0, 2] * s2 + R[0, 3] * s3 + d[0],
              R[1, 0] * s0 + R[1, 1] * s1 + R[1, 2] * s2 + R[1, 3] * s3 + d[1],
              R[2, 0] * s0 + R[2, 1] * s1 + R[2, 2] * s2 + R[2, 3] * s3 + d[2])
    return (b[0], b[1], b[2], b[3], b[4], b[5],
            (m[0] - w0) / (up if m[0] > w0 else down), (m[1] - w1) / (up if m[1] > w1 else down),
            (m[2] - w2) / (up if m[2] > w2 else down), (m[3] - w3) / (up if m[3] > w3 else down))


@njit(cache=True, error_model='numpy', inline='always')
def _rk4(P, S, t, tau):
    x, W = S.x, S.work
    h = P.dt
    h2 = h / 2
    t_mid = S.f[1]
    da, db, dc = W[0], W[1], W[2]
    if P.dist_kind.shape[0]:
        _disturbance(P, t, t_mid, da)
        _disturbance(P, t + h2, t_mid, db)
        _disturbance(P, t + h, t_mid, dc)
    else:
        for i in range(3):
            da[i] = db[i] = dc[i] = 0.0
    h6 = h / 6
    J, Ji = S.J, S.Ji
    if P.ideal:
        tx, ty, tz = tau[0], tau[1], tau[2]
        x0, x1, x2, x3, x4, x5 = x[0], x[1], x[2], x[3], x[4], x[5]
        a = _body(J, Ji, x0, x1, x2, x3, x4, tx + da[0], ty + da[1], tz + da[2])
        b = _body(J, Ji, x0 + h2 * a[0], x1 + h2 * a[1], x2 + h2 * a[2], x3 + h2 * a[3],
                  x4 + h2 * a[4], tx + db[0], ty + db[1], tz + db[2])
        c = _body(J, Ji, x0 + h2 * b[0], x1 + h2 * b[1], x2 + h2 * b[2], x3 + h2 * b[3],
                  x4 + h2 * b[4], tx + db[0], ty + db[1], tz + db[2])
        d = _body(J, Ji, x0 + h * c[0], x1 + h * c[1], x2 + h * c[2], x3 + h * c[3],
                  x4 + h * c[4], tx + dc[0], ty + dc[1], tz + dc[2])
        x[0] = x0 + h6 * (a[0] + 2 * b[0] + 2 * c[0] + d[0])
        x[1] = x1 + h6 * (a[1] + 2 * b[1] + 2 * c[1] + d[1])
        x[2] = x2 + h6 * (a[2] + 2 * b[2] + 2 * c[2] + d[2])
        x[3] = x3 + h6 * (a[3] + 2 * b[3] + 2 * c[3] + d[3])
        x[4] = x4 + h6 * (a[4] + 2 * b[4] + 2 * c[4] + d[4])
        x[5] = x5 + h6 * (a[5] + 2 * b[5] + 2 * c[5] + d[5])
        return
    R, m, up, down = P.rotor, S.wcmd, P.tau_up, P.tau_down
    x0, x1, x2, x3, x4, x5, x6, x7, x8, x9 = (x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7],
                                              x[8], x[9])
    a = _full(J, Ji, R, m, up, down, x0, x1, x2, x3, x4, x6, x7, x8, x9, da)
    b = _full(J, Ji, R, m, up, down, x0 + h2 * a[0], x1 + h2 * a[1], x2 + h2 * a[2],
              x3 + h2 * a[3], x4 + h2 * a[4], x6 + h2 * a[6], x7 + h2 * a[7], x8 + h2 * a[8],
              x9 + h2 * a[9], db)
    c = _full(J, Ji, R, m, up, down, x0 + h2 * b[0], x1 + h2 * b[1], x2 + h2 * b[2],
              x3 + h2 * b[3], x4 + h2 * b[4], x6 + h2 * b[6], x7 + h2 * b[7], x8 + h2 * b[8],
              x9 + h2 * b[9], db)
    d = _full(J, Ji, R, m, up, down, x0 + h * c[0], x1 + h * c[1], x2 + h * c[2],
              x3 + h * c[3], x4 + h * c[4], x6 + h * c[6], x7 + h * c[7], x8 + h * c[8],
              x9 + h * c[9], dc)
    x[0] = x0 + h6 * (a[0] + 2 * b[0] + 2 * c[0] + d[0])
    x[1] = x1 + h6 * (a[1] + 2 * b[1] + 2 * c[1] + d[1])
    x[2] = x2 + h6 * (a[2] + 2 * b[2] + 2 * c[2] + d[2])
    x[3] = x3 + h6 * (a[3] + 2 * b[3] + 2 * c[3] + d[3])
    x[4] = x4 + h6 * (a[4] + 2 * b[4] + 2 * c[4] + d[4])
    x[5] = x5 + h6 * (a[5] + 2 * b[5] + 2 * c[5] + d[5])
    x[6] = x6 + h6 * (a[6] + 2 * b[6] + 2 * c[6] + d[6])
    x[7] = x7 + h6 * (a[7] + 2 * b[7] + 2 * c[7] + d[7])
    x[8] = x8 + h6 * (a[8] + 2 * b[8] + 2 * c[8] + d[8])
    x[9] = x9 + h6 * (a[9] + 2 * b[9] + 2 * c[9] + d[9])


@njit(cache=True, error_model='numpy', inline='always')
def _push_measurement(P, S):
    """Step 8 of the plant: the (delayed, noisy) measurement of the current state into S.meas."""
    x, pc = S.x, S.i[2]
    nm = P.n_meas
    if nm:
        row = S.meas_hist[pc % (nm + 1)]
        for i in range(6):
            row[i] = x[i]
        src = S.meas_hist[max(0, pc - nm) % (nm + 1)]
        for i in range(3):
            S.meas[i] = src[3 + i]
            S.meas[3 + i] = src[i]
    else:
        for i in range(3):
            S.meas[i] = x[3 + i]
            S.meas[3 + i] = x[i]
    if P.noise.shape[1]:
        nz = P.noise[pc]
        j = 0
        if P.angle_noise_on:
            for i in range(3):
                S.meas[i] = S.meas[i] + P.angle_noise[i] * nz[i]
            j = 3
        if P.gyro_noise_on:
            for i in range(3):
                S.meas[3 + i] = S.meas[3 + i] + P.gyro_noise[i] * nz[j + i]
        if P.gyro_bias_on:
            for i in range(3):
                S.meas[3 + i] = S.meas[3 + i] + P.gyro_bias[i]
    elif P.gyro_bias_on:
        for i in range(3):
            S.meas[3 + i] = S.meas[3 + i] + P.gyro_bias[i]
    S.i[2] = pc + 1


@njit(cache=True, error_model='numpy', inline='always')
def plant_advance(P, S, c0, c1, c2):
    """AttitudePlant.advance for the command (c0, c1, c2)."""
    dt = P.dt
    t = S.f[0]
    ev = S.i[1]
    while ev < P.ev_time.shape[0] and P.ev_time[ev] <= t + 0.5 * dt:
        for i in range(9):
            S.J[i] = P.ev_J[ev, i]
            S.Ji[i] = P.ev_Ji[ev, i]
        ev += 1
    S.i[1] = ev
    # guard, delay, saturation, dead zone
    if not math.isfinite(c0 + c1 + c2):
        S.i[3] += 1
        c0, c1, c2 = S.last_cmd[0], S.last_cmd[1], S.last_cmd[2]
    S.last_cmd[0], S.last_cmd[1], S.last_cmd[2] = c0, c1, c2
    if P.n_in:
        j = S.i[4]
        row = S.in_fifo[j]
        o0, o1, o2 = row[0], row[1], row[2]
        row[0], row[1], row[2] = c0, c1, c2
        S.i[4] = (j + 1) % P.n_in
        c0, c1, c2 = o0, o1, o2
    tau = S.tau
    lim = P.limit
    tau[0] = lim[0] if c0 > lim[0] else (-lim[0] if c0 < -lim[0] else c0)
    tau[1] = lim[1] if c1 > lim[1] else (-lim[1] if c1 < -lim[1] else c1)
    tau[2] = lim[2] if c2 > lim[2] else (-lim[2] if c2 < -lim[2] else c2)
    if P.dz_on:
        for i in range(3):
            v = tau[i]
            m_r, m_l, b_r, b_l = P.dz[i, 0], P.dz[i, 1], P.dz[i, 2], P.dz[i, 3]
            tau[i] = m_r * (v - b_r) if v >= b_r else (m_l * (v - b_l) if v <= b_l else 0.0)
    S.f[1] = t + 0.5 * dt
    if not P.ideal:
        B = P.binv
        lo, hi, kt, th = P.fmin, P.fmax, P.k_thrust, P.thrust
        for i in range(4):
            f = B[i, 0] * th + B[i, 1] * tau[0] + B[i, 2] * tau[1] + B[i, 3] * tau[2]
            S.wcmd[i] = math.sqrt((lo if f < lo else hi if f > hi else f) / kt)
    _rk4(P, S, t, tau)
    S.i[0] += 1
    S.f[0] = S.i[0] * dt
    if P.ideal:
        S.applied[0], S.applied[1], S.applied[2] = tau[0], tau[1], tau[2]
    else:
        x, R = S.x, P.rotor
        w0, w1, w2, w3 = x[6] * x[6], x[7] * x[7], x[8] * x[8], x[9] * x[9]
        for j in range(3):
            S.applied[j] = R[j, 0] * w0 + R[j, 1] * w1 + R[j, 2] * w2 + R[j, 3] * w3
    _push_measurement(P, S)


# ---- stages ------------------------------------------------------------------------------------
@njit(cache=True, error_model='numpy', inline='always')
def _gyro_bias_rates(G, a, r, out):
    """GyroBiasEstimator.step: corrected rates into out; the new estimate pending in G."""
    if G.f[0] == 0.0:                           # first sample: a_hat = a, b_hat = 0
        for i in range(3):
            G.a_new[i] = a[i]
            G.b_new[i] = 0.0
            G.r_new[i] = r[i]
            out[i] = r[i]
        return
    h2 = 0.5 * G.dt
    for i in range(3):
        pred = G.a_hat[i] + h2 * (G.r_prev[i] + r[i]) - G.dt * G.b_hat[i]
        d = a[i] - pred
        d -= TWO_PI * math.floor((d + math.pi) / TWO_PI)
        G.a_new[i] = pred + G.l1[i] * d
        G.b_new[i] = G.b_hat[i] - G.l2[i] * d
        G.r_new[i] = r[i]
        out[i] = r[i] - G.b_new[i]


@njit(cache=True, error_model='numpy', inline='always')
def _gyro_bias_commit(G):
    for i in range(3):
        G.a_hat[i] = G.a_new[i]
        G.b_hat[i] = G.b_new[i]
        G.r_prev[i] = G.r_new[i]
    G.f[0] = 1.0


@njit(cache=True, error_model='numpy', inline='always')
def _clip(x, lim):
    return lim if x > lim else (-lim if x < -lim else x)


@njit(cache=True, error_model='numpy', inline='always')
def _ppf_angles(F, t, y, xm, out):
    """PPF.transform (robust/ppf.py, saturate=True): the angles the law is given into out."""
    if F.f[0] == 0.0:                           # the envelope starts at the first sample
        F.f[0], F.f[1] = 1.0, t
    tt = max(0.0, t - F.f[1])
    s = (F.T - tt) / F.T
    s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
    P = (1.0 - F.k_a) * s ** (2.0 * F.m) + F.k_a
    for j in range(3):
        w = F.kappa[j] * P                      # F_l = F_u: one width per axis
        z = xm[j] - y[j]
        lo, hi = -w * (1.0 - 1e-9), w * (1.0 - 1e-9)
        z = lo if z < lo else (hi if z > hi else z)
        eps = 0.5 * (math.log1p(z / w) - math.log1p(-z / w))
        F.seen[j] = F.kappa[j] * P * eps
        out[j] = xm[j] - F.seen[j]


@njit(cache=True, error_model='numpy', inline='always')
def _dob_torque(D, j, x):
    """DOB.compensate on axis j: the law's torque less the share of J d_hat."""
    return x - D.share * D.J[j] * D.dhat[j]


@njit(cache=True, error_model='numpy', inline='always')
def _dob_hist(D, j):
    """The history part of the Caputo operator at the next sample (CaputoDerivative.peek):
    SOE memory (constant order) or the short memory's weights of this sample (variable)."""
    item = 0.0 - D.prev[j]
    if D.kind == 0:
        out = D.lead * item
        if D.rho.shape[0]:
            s = 0.0
            for q in range(D.rho.shape[0]):
                s += D.H[q, j]
            out = out + s
        return out
    keep = D.keep
    out = D.tab[0] * item
    s = 0.0
    q0 = D.i[1] % keep
    for c in range(keep):                       # oldest (lag keep) to newest (lag 1)
        s += D.buf[(q0 + c) % keep, j] * D.tab[keep - c]
    return out + s


@njit(cache=True, error_model='numpy', inline='always')
def _dob_advance(D):
    """The memory at the next sample (SOEMemory.advance; ShortMemory's table of q(t_n))."""
    if D.kind == 0:
        if D.i[2]:
            H = D.H
            for q in range(H.shape[0]):
                for j in range(3):
                    H[q, j] = H[q, j] * D.rho[q] + D.coef[q] * D.pend[j]
            if D.i[1] % 512 == 0:               # decayed modes: no denormals
                for q in range(H.shape[0]):
                    for j in range(3):
                        if abs(H[q, j]) < 1e-250:
                            H[q, j] = 0.0
            D.i[2] = 0
        return D.lead
    q0 = D.q0
    a = q0 + (1.0 - q0) * math.exp(-(D.i[0] * D.h))
    c0 = D.h ** (-a) * (1.0 / math.gamma(2.0 - a))     # scaled_l1 (scipy's rgamma there)
    if a != D.f[0]:                             # the L1 weights of this order
        D.f[0] = a
        p = 1.0 - a
        D.tab[0] = c0 * 1.0
        for lag in range(1, D.keep + 1):
            k = lag + 1.0
            D.tab[lag] = c0 * (-(k ** p) * math.expm1(p * math.log1p(-1.0 / k)))
    return c0


@njit(cache=True, error_model='numpy', inline='always')
def _dob_update(D, r, u):
    """DisturbanceObserver.step (robust/dob.py) with x = the rates r and known = u / J (the torque
    sent): d_hat for the next sample. chi solved implicitly, d0 = 0."""
    c = D.c
    if D.i[0] == 0:
        for j in range(3):
            chi = 0.0 - c[j] * r[j]
            D.prev[j] = chi
            D.dhat[j] = chi + c[j] * r[j]
        D.i[0] = 1
        return
    lead = _dob_advance(D)
    for j in range(3):
        hist = _dob_hist(D, j)
        drive = c[j] * (c[j] * r[j] + u[j] / D.J[j])
        chi = -(drive + hist) / (lead + c[j])
        item = chi - D.prev[j]
        if D.kind == 0:
            D.pend[j] = item
        else:
            D.buf[D.i[1] % D.keep, j] = item
        D.prev[j] = chi
        D.dhat[j] = chi + c[j] * r[j]
    D.i[0] += 1
    D.i[1] += 1
    D.i[2] = 1


@njit(cache=True, error_model='numpy', inline='always')
def _dz_inverse(Z, j, u, m_r, mb_r, m_l, mb_l):
    """DI(u) of eq 12 on axis j (AdaptiveDeadZoneInverse.inverse) with the given estimates."""
    pr = 0.5 * (1.0 + math.tanh(u / Z.eps[j]))
    return (u + mb_r) / m_r * pr + (u + mb_l) / m_l * (1.0 - pr)


@njit(cache=True, error_model='numpy', inline='always')
def _dz_fixed(Z, u, out):
    """DeadZoneInverse.fixed: the held inverse of the saturated command, clipped."""
    th = Z.th
    for j in range(3):
        out[j] = _clip(_dz_inverse(Z, j, u[j], th[j, 0], th[j, 1], th[j, 2], th[j, 3]),
                       Z.lim[j])


@njit(cache=True, error_model='numpy', inline='always')
def _dz_update(Z, y, r, xm, u):
    """AdaptiveDeadZoneInverse.update (eq 28, projection, optional low-pass) with the error signal
    -(e + rate_weight e_dot) (e reduced by the deadband towards zero, then clipped to +-the limit,
    where they are > 0) and the regressor of the last command; an axis whose command u is at the
    torque limit keeps its estimates."""
    s, w = Z.s, Z.w
    for j in range(3):
        e = xm[j] - y[j] + Z.rw * (xm[3 + j] - r[j])
        if Z.eband > 0.0:
            e = e - Z.eband if e > Z.eband else (e + Z.eband if e < -Z.eband else 0.0)
        if Z.elim > 0.0:
            e = -Z.elim if e < -Z.elim else (Z.elim if e > Z.elim else e)
        s[j] = -e
        v = Z.v[j]
        pr = 0.5 * (1.0 + math.tanh(v / Z.eps[j]))
        pl = 1.0 - pr
        w[j, 0], w[j, 1], w[j, 2], w[j, 3] = -pr * v, pr, -pl * v, pl
    if Z.fc > 0.0:
        s, w = Z.s_f, Z.w_f                     # zeros before the first update
        a = Z.dt * Z.fc / (1.0 + Z.dt * Z.fc)
        for j in range(3):
            s[j] = s[j] + a * (Z.s[j] - s[j])
            for c in range(4):
                w[j, c] = w[j, c] + a * (Z.w[j, c] - w[j, c])
    th, lo, hi = Z.th, Z.lower, Z.upper
    for j in range(3):
        if u[j] >= Z.lim[j] or u[j] <= -Z.lim[j]:
            continue                            # at the limit: no dead zone explains e
        for c in range(4):
            raw = -Z.gain[j, c] * w[j, c] * s[j]
            x = th[j, c]
            if (x <= lo[j, c] and raw < 0) or (x >= hi[j, c] and raw > 0):
                raw = 0.0
            x = x + Z.dt * raw
            th[j, c] = lo[j, c] if x < lo[j, c] else (hi[j, c] if x > hi[j, c] else x)


@njit(cache=True, error_model='numpy', inline='always')
def _dz_adapt(Z, y, r, xm, u, out, d, o):
    """DeadZoneInverse.adapt: one update, then the inverse of the saturated command u with the
    estimated break points (shrunk by deadzone_min_break) into out; d[o:o+9] the command and the
    break points b_r, b_l; Z.gr, Z.gl the break points the dither uses."""
    _dz_update(Z, y, r, xm, u)
    th = Z.th
    for j in range(3):
        br, bl = th[j, 1] / th[j, 0], th[j, 3] / th[j, 2]
        mb_r, mb_l = th[j, 1], th[j, 3]
        gr, gl = br, bl
        if Z.bmin > 0.0:                        # only a significant estimate is compensated
            gr = max(br - Z.bmin, 0.0)
            gl = min(bl + Z.bmin, 0.0)
            mb_r, mb_l = th[j, 0] * gr, th[j, 2] * gl
        v = _dz_inverse(Z, j, u[j], th[j, 0], mb_r, th[j, 2], mb_l)
        Z.v[j] = v                              # the next update's regressor: before the clip
        out[j] = _clip(v, Z.lim[j])
        Z.gr[j], Z.gl[j] = gr, gl
        d[o + j], d[o + 3 + j], d[o + 6 + j] = out[j], br, bl


@njit(cache=True, error_model='numpy', inline='always')
def _dither(W, Z, v, d, o):
    """Dither.apply: the square dither of the larger break point added to v, clipped."""
    sg = W.signs[W.i[0] % 4]
    W.i[0] += 1
    for j in range(3):
        a, b = Z.gr[j], -Z.gl[j]
        amp = W.k * (a if a >= b else b)        # np.maximum
        v[j] = _clip(v[j] + amp * sg[j], Z.lim[j])
        d[o + j] = amp


# ---- PID (control/pid.py) ----------------------------------------------------------------------
@njit(cache=True, error_model='numpy', inline='always')
def pid_law(C, S, y, yr, xm, u, d):
    """PID._step: u[0:3], diagnostics into d[0:18]."""
    phi, theta = y[0], y[1]
    sp, cp, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    ad0 = ad1 = ad2 = 0.0
    for j in range(3):
        v = C.att_p[j] * (xm[j] - y[j]) + C.att_ff[j] * xm[3 + j]
        lim = C.rate_max[j]
        v = lim if v > lim else (-lim if v < -lim else v)
        if j == 0:
            ad0 = v
        elif j == 1:
            ad1 = v
        else:
            ad2 = v
    wsp = S.wsp
    w = S.w
    wsp[0], wsp[1], wsp[2] = (ad0 - st * ad2, cp * ad1 + sp * ct * ad2,
                              -sp * ad1 + cp * ct * ad2)
    w[0], w[1], w[2] = (yr[0] - st * yr[2], cp * yr[1] + sp * ct * yr[2],
                        -sp * yr[1] + cp * ct * yr[2])
    wf_old = S.wf if S.f[0] != 0.0 else w
    lp, dt = C.lp, C.dt
    for j in range(3):
        S.wf_new[j] = wf_old[j] + lp * (w[j] - wf_old[j])
    for j in range(3):
        e = wsp[j] - w[j]
        i = S.i[j]
        di = C.rate_i[j] * e * dt
        if not ((S.sat_dir[j] > 0 and di > 0) or (S.sat_dir[j] < 0 and di < 0)):
            i += di
        il = C.rate_i_limit[j]
        i = il if i > il else (-il if i < -il else i)
        S.i_new[j] = i
        u[j] = (C.rate_p[j] * e + i - C.rate_d[j] * (S.wf_new[j] - wf_old[j]) / dt
                + C.rate_ff[j] * wsp[j])
        ea = xm[j] - y[j]
        o = 6 * j
        d[o], d[o + 1], d[o + 2], d[o + 3], d[o + 4], d[o + 5] = ea, ea, 0.0, wsp[j], e, i
    return True


@njit(cache=True, error_model='numpy', inline='always')
def pid_after(C, S, u, v):
    for j in range(3):
        S.i[j] = S.i_new[j]
        S.wf[j] = S.wf_new[j]
        S.sat_dir[j] = 1 if u[j] > v[j] else (-1 if u[j] < v[j] else 0)
    S.f[0] = 1.0


# ---- the decentralised adaptive laws (control/adaptive.py, dsac.py, asc.py) --------------------
@njit(cache=True, error_model='numpy', inline='always')
def _integrate(C, S, f, out):
    """I_k[f] into out (pure: committed in _commit_integrator)."""
    m = f.shape[0]
    if C.integrator == TRAPEZOID:
        if S.f[0] == 0.0:
            for i in range(m):
                out[i] = 0.0
        else:
            h2 = 0.5 * C.dt
            for i in range(m):
                out[i] = S.acc[i] + h2 * (S.f_prev[i] + f[i])
        return
    # SOE memory of the Riemann-Liouville integral (fractional/_memory.py, operators.py RLIntegral)
    if S.f[0] == 0.0:                            # n == 0: the operator is 0 at t = 0
        for i in range(m):
            out[i] = 0.0
        return
    H = S.H
    if S.f[2] != 0.0:                            # pending item of the last sample: advance
        for q in range(H.shape[0]):
            c0, c1, rho = C.soe_coef[q, 0], C.soe_coef[q, 1], C.soe_rho[q]
            for i in range(m):
                H[q, i] = H[q, i] * rho + (c0 * S.pend[0, i] + c1 * S.pend[1, i])
        if S.f[3] % 512 == 0:
            for q in range(H.shape[0]):
                for i in range(m):
                    if abs(H[q, i]) < 1e-250:
                        H[q, i] = 0.0
        S.f[2] = 0.0
    w0, w1, lead = C.soe_w[0], C.soe_w[1], C.soe_lead
    h2 = 0.5 * C.dt
    for i in range(m):
        if C.int_b[i]:                           # FO-DSAC's K_Ib at order 1 (offset_order)
            out[i] = S.acc[i] + h2 * (S.f_prev[i] + f[i])
            continue
        hist = w0 * S.f_prev[i] + w1 * 0.0
        s = 0.0
        for q in range(H.shape[0]):
            s += H[q, i]
        out[i] = lead * f[i] + (hist + s)


@njit(cache=True, error_model='numpy', inline='always')
def _commit_integrator(C, S, f, out):
    m = f.shape[0]
    if C.integrator == TRAPEZOID:
        for i in range(m):
            S.acc[i] = out[i]
            S.f_prev[i] = f[i]
        S.f[0] = 1.0
        return
    if S.f[0] != 0.0:                            # n >= 1: the interval joins the memory
        for i in range(m):
            S.pend[0, i] = S.f_prev[i]
            S.pend[1, i] = f[i]
        S.f[2] = 1.0
        S.f[3] += 1.0
    for i in range(m):
        S.f_prev[i] = f[i]
        if C.int_b[i]:
            S.acc[i] = out[i]
    S.f[0] = 1.0


@njit(cache=True, error_model='numpy', inline='always')
def _pfc_y(C, S, j, u):
    """y_f of axis j (first-order PFC: its state)."""
    return S.pfc[j]


@njit(cache=True, error_model='numpy', inline='always')
def _pfc_ydot(C, S, j, u):
    return C.pfc_s0[j] * (C.pfc_D[j] * u - S.pfc[j])


@njit(cache=True, error_model='numpy', inline='always')
def adapt(C, S, w, wb, r, d, o, u):
    """DecentralisedAdaptive._adapt: u[0:3]; the gains K (3 nc), K_I (3 nc) and the projection
    flags into d from offset o. False: a non-finite law."""
    nc = C.nc
    m = 3 * nc
    wr, f, kn, k = S.wr, S.fv, S.kn, S.k
    kI = S.kI
    if not C.adapt_on:
        for j in range(3):
            acc = 0.0
            for c in range(nc):
                i = j * nc + c
                acc += C.k0[i] * r[i]
            u[j] = acc
        for i in range(m):
            d[o + i] = C.k0[i]
            d[o + m + i] = C.k0[i]
            kn[i] = C.k0[i]
            k[i] = C.k0[i]
        d[o + 2 * m], d[o + 2 * m + 1], d[o + 2 * m + 2] = 0.0, 0.0, 0.0
        return True
    for j in range(3):
        for c in range(nc):
            i = j * nc + c
            wr[i] = (wb[j] if C.ff[c] else w[j]) * r[i]
    if C.robust:
        for j in range(3):
            a = abs(w[j])
            inside = a < C.dead_band[j]
            on = 0.0 if inside else 1.0
            lk = C.freeze if inside else 1.0
            for c in range(nc):
                i = j * nc + c
                f[i] = (on * C.gi[i] * wr[i]
                        - lk * (C.sig[i] + C.em[i] * a) * (kI[i] - C.kt[i]))
    else:
        for i in range(m):
            f[i] = C.gi[i] * wr[i] - C.sig[i] * kI[i]
    p0 = p1 = p2 = 0.0
    for i in range(m):
        b, v = C.bnd[i], f[i]
        if (kI[i] >= b and v > 0.0) or (kI[i] <= -b and v < 0.0):
            f[i] = 0.0
            j = i // nc
            if j == 0:
                p0 = 1.0
            elif j == 1:
                p1 = 1.0
            else:
                p2 = 1.0
    tot = 0.0
    for i in range(m):
        tot += f[i]
    if not math.isfinite(tot):
        return False
    _integrate(C, S, f, S.integ)
    for i in range(m):
        kn[i] = C.k0[i] + S.integ[i]
    for i in range(m):
        b, x = C.bnd[i], kn[i]
        if x > b or x < -b:
            kn[i] = b if x > 0.0 else -b
            j = i // nc
            if j == 0:
                p0 = 1.0
            elif j == 1:
                p1 = 1.0
            else:
                p2 = 1.0
    if C.clip_p:
        for i in range(m):
            x, b = C.gp[i] * wr[i], C.pb[i]
            k[i] = (b if x > b else (-b if x < -b else x)) + kn[i]
    else:
        for i in range(m):
            k[i] = C.gp[i] * wr[i] + kn[i]
    for j in range(3):
        acc = 0.0
        for c in range(nc):
            i = j * nc + c
            acc = acc + k[i] * r[i]
        u[j] = acc
    for i in range(m):
        d[o + i] = k[i]
        d[o + m + i] = kn[i]
    d[o + 2 * m], d[o + 2 * m + 1], d[o + 2 * m + 2] = p0, p1, p2
    return True


@njit(cache=True, error_model='numpy', inline='always')
def _ff_part(C, S, r, j):
    """The feedforward (FF_GROUPS) part of axis j's command: sum of K r over the ff components."""
    acc = 0.0
    for c in range(C.nc):
        if C.ff[c]:
            i = j * C.nc + c
            acc += S.k[i] * r[i]
    return acc


@njit(cache=True, error_model='numpy', inline='always')
def _body_rates_of(phi, theta, a0, a1, a2):
    """kinematics.body_rates_floats: omega = N(a) a_dot."""
    sp, cp = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    return a0 - st * a2, cp * a1 + sp * ct * a2, -sp * a1 + cp * ct * a2


@njit(cache=True, error_model='numpy', inline='always')
def adaptive_after(C, S, r, v):
    """DecentralisedAdaptive._after_output (and ASC's) for the saturated torque v."""
    m = 3 * C.nc
    for i in range(m):
        S.kI[i] = S.kn[i]
    if C.adapt_on:
        _commit_integrator(C, S, S.fv, S.integ)
    for j in range(3):
        x = v[j]
        if C.has_pfc:
            if C.any_ff:
                x = v[j] - _ff_part(C, S, r, j)
            S.pfc[j] = C.pfc_a[j] * S.pfc[j] + C.pfc_b[j] * x
        S.u_prev[j] = x
    if C.variant == ASC:
        lim = C.limit
        for j in range(3):
            S.at_lim[j] = 1.0 if v[j] >= lim[j] else (-1.0 if v[j] <= -lim[j] else 0.0)
            e = S.e_new[j]
            if not ((v[j] >= lim[j] and e > 0.0) or (v[j] <= -lim[j] and e < 0.0)):
                S.ie[j] = S.ie_new[j]
            S.e_prev[j] = e
        S.f[1] = 1.0                                # not the first step any more
        if C.pfc_ref:
            for j in range(3):
                S.pfc_star[j] = C.pfc_a[j] * S.pfc_star[j] + C.pfc_b[j] * S.us_new[j]
                S.us_prev[j] = S.us_new[j]
                S.w_prev[j] = S.w_new[j]
            S.f[4] = 1.0


@njit(cache=True, error_model='numpy', inline='always')
def _output_error(C, S, y, yr, xm):
    """(e_a per axis, y_f per axis): the output error y_m - y - y_f of DSAC and SAC."""
    if C.out_sum:
        ym0, ym1, ym2 = xm[0] + xm[3], xm[1] + xm[4], xm[2] + xm[5]
        yv0, yv1, yv2 = y[0] + yr[0], y[1] + yr[1], y[2] + yr[2]
    else:
        ym0, ym1, ym2 = xm[0], xm[1], xm[2]
        yv0, yv1, yv2 = y[0], y[1], y[2]
    if C.has_pfc:
        f0, f1, f2 = (_pfc_y(C, S, 0, S.u_prev[0]), _pfc_y(C, S, 1, S.u_prev[1]),
                      _pfc_y(C, S, 2, S.u_prev[2]))
    else:
        f0 = f1 = f2 = 0.0
    return ym0 - yv0 - f0, ym1 - yv1 - f1, ym2 - yv2 - f2, f0, f1, f2


@njit(cache=True, error_model='numpy', inline='always')
def dsac_law(C, S, y, yr, xm, um, u, d):
    """DSAC._step (and FO-DSAC's: only the integrator differs)."""
    e0, e1, e2, f0, f1, f2 = _output_error(C, S, y, yr, xm)
    r = S.r
    nc = C.nc
    ea = (e0, e1, e2)
    for j in range(3):
        o = j * nc
        r[o], r[o + 1], r[o + 2], r[o + 3] = ea[j], xm[j], xm[3 + j], um[j]
        if nc == 5:
            r[o + 4] = 1.0
    d[0], d[1], d[2], d[3], d[4], d[5] = e0, e1, e2, f0, f1, f2
    d[6], d[7], d[8] = xm[0] - y[0], xm[1] - y[1], xm[2] - y[2]
    S.w3[0], S.w3[1], S.w3[2] = e0, e1, e2
    S.wb3[0], S.wb3[1], S.wb3[2] = d[6], d[7], d[8]
    return adapt(C, S, S.w3, S.wb3, r, d, 9, u)


@njit(cache=True, error_model='numpy', inline='always')
def asc_law(C, S, y, yr, xm, um, u, d):
    """ASC._step."""
    up = S.u_prev
    h2 = 0.0 if S.f[1] == 0.0 else 0.5 * C.dt
    if C.has_pfc:
        f0, f1, f2 = _pfc_y(C, S, 0, up[0]), _pfc_y(C, S, 1, up[1]), _pfc_y(C, S, 2, up[2])
        fd0, fd1, fd2 = (_pfc_ydot(C, S, 0, up[0]), _pfc_ydot(C, S, 1, up[1]),
                         _pfc_ydot(C, S, 2, up[2]))
    else:
        f0 = f1 = f2 = fd0 = fd1 = fd2 = 0.0
    if C.pfc_ref:
        us = S.us_prev
        f0 -= S.pfc_star[0]
        f1 -= S.pfc_star[1]
        f2 -= S.pfc_star[2]
        fd0 -= C.pfc_s0[0] * (C.pfc_D[0] * us[0] - S.pfc_star[0])
        fd1 -= C.pfc_s0[1] * (C.pfc_D[1] * us[1] - S.pfc_star[1])
        fd2 -= C.pfc_s0[2] * (C.pfc_D[2] * us[2] - S.pfc_star[2])
        # u* of the nominal rigid body on the model trajectory (ASC._ideal_torque)
        sp, cp = math.sin(xm[0]), math.cos(xm[0])
        st, ct = math.sin(xm[1]), math.cos(xm[1])
        wn = S.w_new
        wn[0] = xm[3] - st * xm[5]
        wn[1] = cp * xm[4] + sp * ct * xm[5]
        wn[2] = -sp * xm[4] + cp * ct * xm[5]
        if S.f[4] == 0.0:
            S.us_new[0] = S.us_new[1] = S.us_new[2] = 0.0
        else:
            wp, jn, dt = S.w_prev, C.jn, C.dt
            S.us_new[0] = jn[0] * (wn[0] - wp[0]) / dt + (jn[2] - jn[1]) * wn[1] * wn[2]
            S.us_new[1] = jn[1] * (wn[1] - wp[1]) / dt + (jn[0] - jn[2]) * wn[2] * wn[0]
            S.us_new[2] = jn[2] * (wn[2] - wp[2]) / dt + (jn[1] - jn[0]) * wn[0] * wn[1]
            if C.euler_out:        # stage body_torques: u* = J W(y_m) J^-1 tau*
                p_, q_, r_ = S.us_new[0] / jn[0], S.us_new[1] / jn[1], S.us_new[2] / jn[2]
                a_ = sp * q_ + cp * r_
                S.us_new[0] = jn[0] * (p_ + a_ * st / ct)
                S.us_new[1] = jn[1] * (cp * q_ - sp * r_)
                S.us_new[2] = jn[2] * (a_ / ct)
    e0, e1, e2 = xm[0] - y[0] - f0, xm[1] - y[1] - f1, xm[2] - y[2] - f2
    ie, ep = S.ie, S.e_prev
    i0, i1, i2 = ie[0] + h2 * (e0 + ep[0]), ie[1] + h2 * (e1 + ep[1]), ie[2] + h2 * (e2 + ep[2])
    l0, l1, l2 = C.ilim[0], C.ilim[1], C.ilim[2]
    i0 = l0 if i0 > l0 else (-l0 if i0 < -l0 else i0)
    i1 = l1 if i1 > l1 else (-l1 if i1 < -l1 else i1)
    i2 = l2 if i2 > l2 else (-l2 if i2 < -l2 else i2)
    a0, a1, a2 = C.lam[0], C.lam[1], C.lam[2]
    p0, p1, p2 = e0 + a0 * i0, e1 + a1 * i1, e2 + a2 * i2
    s0 = C.T[0] * (xm[3] - yr[0] - fd0 + a0 * e0) + p0
    s1 = C.T[1] * (xm[4] - yr[1] - fd1 + a1 * e1) + p1
    s2 = C.T[2] * (xm[5] - yr[2] - fd2 + a2 * e2) + p2
    r = S.r
    ea, ps = (e0, e1, e2), (p0, p1, p2)
    for j in range(3):
        o = 6 * j
        r[o], r[o + 1], r[o + 2], r[o + 3], r[o + 4], r[o + 5] = (ea[j], ps[j], xm[j], xm[3 + j],
                                                                  um[j], 1.0)
    d[0], d[1], d[2], d[3], d[4] = e0, f0, xm[0] - y[0], p0, s0
    d[5], d[6], d[7], d[8], d[9] = e1, f1, xm[1] - y[1], p1, s1
    d[10], d[11], d[12], d[13], d[14] = e2, f2, xm[2] - y[2], p2, s2
    w = S.w3
    w[0], w[1], w[2] = s0, s1, s2
    if C.pbnd_on:                                    # ASC._bounded
        for j in range(3):
            big = 0.0
            for c in range(6):
                x = abs(C.gp[6 * j + c] * r[6 * j + c])
                if c == 0 or x > big:
                    big = x
            big = big * abs(w[j])
            if big > C.pbnd[j]:
                w[j] = w[j] * C.pbnd[j] / big
    S.wb3[0], S.wb3[1], S.wb3[2] = d[2], d[7], d[12]
    for j in range(3):               # K_b held while the torque is at its limit toward e
        if S.at_lim[j] * S.wb3[j] > 0.0:
            S.wb3[j] = 0.0
    ok = adapt(C, S, w, S.wb3, r, d, 15, u)
    if ok:
        S.ie_new[0], S.ie_new[1], S.ie_new[2] = i0, i1, i2
        S.e_new[0], S.e_new[1], S.e_new[2] = e0, e1, e2
    return ok


@njit(cache=True, error_model='numpy', inline='always')
def sac_law(C, S, y, yr, xm, um, u, d):
    """SAC._step: full 3 x 12 gain matrices on r = [e_a; x_m; u_m]."""
    e = S.w3
    e[0], e[1], e[2], f0, f1, f2 = _output_error(C, S, y, yr, xm)
    r = S.r
    for i in range(3):
        r[i] = e[i]
        r[9 + i] = um[i]
    for i in range(6):
        r[3 + i] = xm[i]
    KI, f, KN, K = S.sKI, S.sf, S.sKI_new, S.sK
    proj = S.wb3
    for i in range(3):
        proj[i] = 0.0
        for c in range(12):
            er = e[i] * r[c]
            v = er * C.sgi[c] - KI[i, c] * C.ssg[c] if C.adapt_on else 0.0
            b = C.sbd[c]
            if (KI[i, c] >= b and v > 0) or (KI[i, c] <= -b and v < 0):
                v = 0.0
                proj[i] = 1.0
            f[i, c] = v
    tot = 0.0
    for i in range(3):
        for c in range(12):
            tot += f[i, c]
    if not math.isfinite(tot):
        return False
    h2 = 0.5 * C.dt
    for i in range(3):
        acc = 0.0
        for c in range(12):
            a = S.sacc[i, c] if S.f[0] == 0.0 else S.sacc[i, c] + h2 * (S.sfp[i, c] + f[i, c])
            S.sacc_new[i, c] = a
            x = C.sk0[i, c] + a
            b = C.sbd[c]
            if abs(x) > b:
                proj[i] = 1.0
            x = -b if x < -b else (b if x > b else x)
            KN[i, c] = x
            kp = e[i] * r[c] * C.sgp[c] if C.adapt_on else 0.0 * (e[i] * r[c])
            if C.clip_sac:
                pb = C.spb[i]
                kp = -pb if kp < -pb else (pb if kp > pb else kp)
            K[i, c] = kp + x
            acc += K[i, c] * r[c]
        u[i] = acc
    for j in range(3):
        o = 12 * j
        d[o], d[o + 1], d[o + 2], d[o + 3] = e[j], (f0, f1, f2)[j], xm[j] - y[j], proj[j]
        d[o + 4], d[o + 5], d[o + 6], d[o + 7] = K[j, j], KN[j, j], K[j, 3 + j], KN[j, 3 + j]
        d[o + 8], d[o + 9], d[o + 10], d[o + 11] = (K[j, 6 + j], KN[j, 6 + j], K[j, 9 + j],
                                                    KN[j, 9 + j])
    sq = 0.0
    for i in range(3):
        for c in range(12):
            d[36 + 12 * i + c] = K[i, c]
            sq += K[i, c] * K[i, c]
    d[72] = math.sqrt(sq)
    return True


@njit(cache=True, error_model='numpy', inline='always')
def sac_after(C, S, v):
    for i in range(3):
        for c in range(12):
            S.sacc[i, c] = S.sacc_new[i, c]
            S.sfp[i, c] = S.sf[i, c]
            S.sKI[i, c] = S.sKI_new[i, c]
    S.f[0] = 1.0
    for j in range(3):
        if C.has_pfc:
            S.pfc[j] = C.pfc_a[j] * S.pfc[j] + C.pfc_b[j] * v[j]
        S.u_prev[j] = v[j]


@njit(cache=True, error_model='numpy', inline='always')
def _body_torques(B, CA, SA, y, v, out):
    """BodyTorques.map: tau = b + J N(a) J^-1 (v - b), b the law's feedforward (body-frame)
    part (Controller._body_frame_part), clipped to the limit."""
    J, lim = B.bJ, B.limit
    b0 = b1 = b2 = 0.0
    if B.law != PID and CA.variant != SAC and CA.any_ff:
        b0, b1, b2 = (_ff_part(CA, SA, SA.r, 0), _ff_part(CA, SA, SA.r, 1),
                      _ff_part(CA, SA, SA.r, 2))
    w0, w1, w2 = _body_rates_of(y[0], y[1], (v[0] - b0) / J[0], (v[1] - b1) / J[1],
                                (v[2] - b2) / J[2])
    out[0] = b0 + J[0] * w0
    out[1] = b1 + J[1] * w1
    out[2] = b2 + J[2] * w2
    for j in range(3):
        if out[j] > lim[j]:
            out[j] = lim[j]
        elif out[j] < -lim[j]:
            out[j] = -lim[j]


# ---- one controller sample (control/base.py Controller.step_floats) ---------------------------
@njit(cache=True, error_model='numpy', inline='always')
def control_step(B, G, CP, SP, CA, SA, t, y, yr, xm, um, u, d, nlaw):
    """u[0:3] and the diagnostics row d for one sample; B: the base's settings and state (limit,
    held output, last row, fault counter) and the stages after the law (F, D, Z, W)."""
    ok = math.isfinite(t + y[0] + y[1] + y[2] + yr[0] + yr[1] + yr[2] + xm[0] + xm[1] + xm[2]
                       + xm[3] + xm[4] + xm[5] + um[0] + um[1] + um[2])
    rl, ly = B.rl, B.ly
    for i in range(3):
        rl[i] = yr[i]
        ly[i] = y[i]
    if ok:
        if B.gyro_bias:
            _gyro_bias_rates(G, y, yr, rl)
        if B.ppf:
            _ppf_angles(B.F, t, y, xm, ly)
        if B.law == PID:
            ok = pid_law(CP, SP, ly, rl, xm, u, d)
        elif CA.variant == ASC:
            ok = asc_law(CA, SA, ly, rl, xm, um, u, d)
        elif CA.variant == SAC:
            ok = sac_law(CA, SA, ly, rl, xm, um, u, d)
        else:
            ok = dsac_law(CA, SA, ly, rl, xm, um, u, d)
        if ok:
            ok = math.isfinite(u[0] + u[1] + u[2])
    nk = d.shape[0]
    if not ok:
        B.faults[0] += 1
        u[0], u[1], u[2] = B.last_u[0], B.last_u[1], B.last_u[2]
        if B.faults[1]:                       # an accepted sample before: its row, flagged
            for i in range(nk):
                d[i] = B.last_d[i]
        else:
            for i in range(nk):
                d[i] = np.nan
        d[nk - 2], d[nk - 1] = float(B.faults[0]), 1.0
        return
    lim = B.limit
    v = B.v
    s = B.s
    for j in range(3):
        x = _dob_torque(B.D, j, u[j]) if B.dob else u[j]
        s[j] = 0.0
        if x > lim[j]:
            x, s[j] = lim[j], 1.0
        elif x < -lim[j]:
            x, s[j] = -lim[j], 1.0
        v[j] = x
    if B.law == PID:
        pid_after(CP, SP, u, v)
    elif CA.variant == SAC:
        sac_after(CA, SA, v)
    else:
        adaptive_after(CA, SA, SA.r, v)
    o = nlaw
    for j in range(3):
        d[o + 2 * j], d[o + 2 * j + 1] = s[j], v[j]
    o += 6
    # the stages after the saturation (Controller._after_stages), diagnostics in key order
    cmd = B.cmd
    for j in range(3):
        cmd[j] = v[j]
    if B.bt:
        _body_torques(B, CA, SA, y, v, cmd)
        d[o], d[o + 1], d[o + 2] = cmd[0], cmd[1], cmd[2]
        o += 3
        for j in range(3):
            v[j] = cmd[j]                       # the later stages take the body torque
    if B.dz == DZ_FIXED:
        _dz_fixed(B.Z, v, cmd)
        d[o], d[o + 1], d[o + 2] = cmd[0], cmd[1], cmd[2]
        o += 3
    if B.gyro_bias:
        _gyro_bias_commit(G)
        d[o], d[o + 1], d[o + 2] = G.b_hat[0], G.b_hat[1], G.b_hat[2]
        o += 3
    if B.ppf:
        d[o], d[o + 1], d[o + 2] = B.F.seen[0], B.F.seen[1], B.F.seen[2]
        o += 3
    if B.dob:
        D = B.D
        d[o], d[o + 1], d[o + 2] = D.J[0] * D.dhat[0], D.J[1] * D.dhat[1], D.J[2] * D.dhat[2]
        o += 3
        _dob_update(D, rl, cmd)                 # fed the command after a fixed inverse
    if B.dz == DZ_ADAPTIVE:
        _dz_adapt(B.Z, y, rl, xm, v, cmd, d, o)
        o += 9
        if B.dither:
            _dither(B.W, B.Z, cmd, d, o)
            o += 3
    if B.br:                                    # stage body_rates: omega_sp = N(a) u
        cmd[0], cmd[1], cmd[2] = _body_rates_of(y[0], y[1], cmd[0], cmd[1], cmd[2])
        d[o], d[o + 1], d[o + 2] = cmd[0], cmd[1], cmd[2]
        o += 3
    d[o], d[o + 1] = float(B.faults[0]), 0.0
    for j in range(3):
        u[j] = cmd[j]
        B.last_u[j] = cmd[j]
    for i in range(nk):
        B.last_d[i] = d[i]
    B.faults[1] = 1


# ---- the closed loop (control/loop.py ClosedLoop.step, simulation/runner.py run) --------------
@njit(cache=True, nogil=True, error_model='numpy')
def fly(n, dt, SPK, SPF, SPT, SPV, SPN, RC, P, S, B, G, CP, SP, CA, SA, nlaw, rows, diag):
    """n control steps: rows[k] = true state (6), y, y_rate, x_m, u_m, u, applied torque; diag[k]
    the controller's diagnostics. Returns the plant's rejected commands."""
    xm = np.zeros(6)
    xn = np.zeros(6)
    um = np.zeros(3)
    y = np.zeros(3)
    yr = np.zeros(3)
    u = np.zeros(3)
    a, b, c, dd, g, kk = RC[0], RC[1], RC[2], RC[3], RC[4], RC[5]
    if S.i[2] == 0:
        _push_measurement(P, S)          # the plant's measurement at reset
    for k in range(n):
        t = k * dt
        row = rows[k]
        x = S.x
        for i in range(6):
            row[i] = x[i]
        for i in range(3):
            um[i] = setpoint_axis(SPK[i], SPF[i], SPT[i], SPV[i], SPN[i], t)
        m = S.meas
        y[0], y[1], y[2] = m[0], m[1], m[2]
        p, q, r = m[3], m[4], m[5]
        sp, cp, ct = math.sin(y[0]), math.cos(y[0]), math.cos(y[1])
        aa = sp * q + cp * r
        yr[0], yr[1], yr[2] = p + aa * math.sin(y[1]) / ct, cp * q - sp * r, aa / ct
        control_step(B, G, CP, SP, CA, SA, t, y, yr, xm, um, u, diag[k], nlaw)
        plant_advance(P, S, u[0], u[1], u[2])
        for i in range(3):
            row[6 + i] = y[i]
            row[9 + i] = yr[i]
            row[18 + i] = um[i]
            row[21 + i] = u[i]
            row[24 + i] = S.applied[i]
        for i in range(6):
            row[12 + i] = xm[i]
        # the reference model, ZOH exact (models/reference.py)
        for j in range(3):
            xn[j] = a * xm[j] + b * xm[3 + j] + g * um[j]
            xn[3 + j] = c * xm[j] + dd * xm[3 + j] + kk * um[j]
        for i in range(6):
            xm[i] = xn[i]
    return S.i[3]
