"""The compiled step of :mod:`vind.observers.attitude` (numba, no I/O).

The filter's whole state is one float64 vector (layout ``S_*`` below) so that a live producer
can keep it between samples and a batch run can loop over the same step without allocating.
"""

from __future__ import annotations

import math

from vind.geometry import FloatArray
from vind.observers._jit import jit

# --- state layout ----------------------------------------------------------------------------
S_Q_GYR = 0  # 4: q_I_body, strapdown integration of the bias-corrected gyro
S_Q_ACC = 4  # 4: q_E'_I, the inclination correction (rotation of I towards gravity-up)
S_DELTA = 8  # 1: heading offset (rad) about the world z axis, from the magnetometer
S_BIAS = 9  # 3: gyro bias estimate (rad/s), gyro = ω + bias
S_LP_X1 = 12  # 3: low-pass of the accelerometer in the frame I: previous input
S_LP_X2 = 15  # 3: input two samples ago
S_LP_Y1 = 18  # 3: previous output
S_LP_Y2 = 21  # 3: output two samples ago
S_REST_G = 24  # 3: first-order low-pass of the gyro for rest detection
S_REST_A = 27  # 3: same for the accelerometer
S_REST_T = 30  # 1: time (s) the rest criteria have held
S_MAG_NORM = 31  # 1: reference field norm (unit of the magnetometer)
S_MAG_DIP = 32  # 1: reference dip angle (rad)
S_CAND_NORM = 33  # 1: candidate new reference norm, while disturbed
S_CAND_DIP = 34  # 1: candidate new reference dip
S_CAND_T = 35  # 1: time (s) the candidate has been consistent
S_MAG_N = 36  # 1: magnetometer corrections applied so far (fast start)
S_MAG_DIST = 37  # 1: 1.0 while the field is judged disturbed
S_ACC_VAR = 38  # 1: low-pass of (|a| - g)², the accelerometer's disturbance (m²/s⁴)
S_INIT = 39  # 1: 1.0 once the first usable sample has set the state
S_REST = 40  # 1: 1.0 while at rest
S_MAG_REF_N = 41  # 1: samples that went into the reference field (its own fast start)
STATE_SIZE = 42

# --- parameter layout ------------------------------------------------------------------------
P_TAU_ACC = 0  # s: time constant of the accelerometer low-pass in the frame I
P_TAU_MAG = 1  # s: time constant of the heading correction
P_K_BIAS = 2  # 1/s: gain of the bias integrator on the inclination correction
P_BIAS_MAX = 3  # rad/s: the bias estimate is clipped to this magnitude
P_REST_GYR = 4  # rad/s: rest when the gyro stays within this of its low-pass...
P_REST_ACC = 5  # m/s²: ...and the accelerometer within this of its own...
P_REST_T = 6  # s: ...for this long
P_TAU_REST_BIAS = 7  # s: time constant of the bias estimate at rest
P_MAG_NORM_TH = 8  # relative deviation of |m| from the reference that counts as disturbed
P_MAG_DIP_TH = 9  # rad: deviation of the dip angle that counts as disturbed
P_MAG_NEW_T = 10  # s: a new, consistent field is accepted as the reference after this long
P_TAU_MAG_REF = 11  # s: time constant of the reference field's update while undisturbed
P_TAU_REST_LP = 12  # s: time constant of the rest detection's low-pass filters
P_USE_MAG = 13  # 1.0: fuse the magnetometer
P_GRAVITY = 14  # m/s²: the local gravity, for the disturbance estimate
P_TAU_ACC_VAR = 15  # s: time constant of the disturbance estimate
P_K_BIAS_MAG = 16  # 1/s: gain of the bias integrator on the heading correction
P_ACC_DIST_REF = 17  # m²/s⁴: disturbance (|a| - g)² at which the low-pass's τ doubles
PARAM_SIZE = 18

_SQRT2 = math.sqrt(2.0)


@jit
def _rotate(q: FloatArray, o: int, vx: float, vy: float, vz: float) -> tuple[float, float, float]:
    """R(q) v for the unit quaternion stored at ``q[o:o+4]`` (w, x, y, z)."""
    w, x, y, z = q[o], q[o + 1], q[o + 2], q[o + 3]
    # t = 2 (u × v); v' = v + w t + u × t
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


@jit
def _left_multiply(s: FloatArray, o: int, aw: float, ax: float, ay: float, az: float) -> None:
    """``q ← a ⊗ q`` for the quaternion at ``s[o:o+4]``, normalised."""
    bw, bx, by, bz = s[o], s[o + 1], s[o + 2], s[o + 3]
    w = aw * bw - ax * bx - ay * by - az * bz
    x = aw * bx + ax * bw + ay * bz - az * by
    y = aw * by - ax * bz + ay * bw + az * bx
    z = aw * bz + ax * by - ay * bx + az * bw
    n = math.sqrt(w * w + x * x + y * y + z * z)
    s[o], s[o + 1], s[o + 2], s[o + 3] = w / n, x / n, y / n, z / n


@jit
def _body_from_level(s: FloatArray, vx: float, vy: float, vz: float) -> tuple[float, float, float]:
    """Rᵀ(q_E'_I ⊗ q_I_body) v: a vector of the level frame E' in the body frame."""
    aw, ax, ay, az = s[S_Q_ACC], s[S_Q_ACC + 1], s[S_Q_ACC + 2], s[S_Q_ACC + 3]
    bw, bx, by, bz = s[S_Q_GYR], s[S_Q_GYR + 1], s[S_Q_GYR + 2], s[S_Q_GYR + 3]
    w = aw * bw - ax * bx - ay * by - az * bz
    # the conjugate's vector part (the inverse rotation)
    x = -(aw * bx + ax * bw + ay * bz - az * by)
    y = -(aw * by - ax * bz + ay * bw + az * bx)
    z = -(aw * bz + ax * by - ay * bx + az * bw)
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


@jit
def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


@jit
def attitude_output(s: FloatArray, q_out: FloatArray) -> None:
    """``q_world_body = q_z(δ) ⊗ q_E'_I ⊗ q_I_body`` into ``q_out`` (4,)."""
    aw, ax, ay, az = s[S_Q_ACC], s[S_Q_ACC + 1], s[S_Q_ACC + 2], s[S_Q_ACC + 3]
    bw, bx, by, bz = s[S_Q_GYR], s[S_Q_GYR + 1], s[S_Q_GYR + 2], s[S_Q_GYR + 3]
    w = aw * bw - ax * bx - ay * by - az * bz
    x = aw * bx + ax * bw + ay * bz - az * by
    y = aw * by - ax * bz + ay * bw + az * bx
    z = aw * bz + ax * by - ay * bx + az * bw
    h = 0.5 * s[S_DELTA]
    cw, cz = math.cos(h), math.sin(h)
    q_out[0] = cw * w - cz * z
    q_out[1] = cw * x - cz * y
    q_out[2] = cw * y + cz * x
    q_out[3] = cw * z + cz * w


@jit
def _set_inclination(s: FloatArray, vx: float, vy: float, vz: float) -> None:
    """``q_acc ← c ⊗ q_acc`` with c the shortest rotation taking the unit vector v to e_z."""
    w = math.sqrt(max(0.5 * (1.0 + vz), 0.0))
    if w > 1e-6:
        _left_multiply(s, S_Q_ACC, w, 0.5 * vy / w, -0.5 * vx / w, 0.0)
    else:
        _left_multiply(s, S_Q_ACC, 0.0, 1.0, 0.0, 0.0)


@jit
def _mag_step(s: FloatArray, p: FloatArray, m: FloatArray, dt: float) -> None:
    mx, my, mz = m[0], m[1], m[2]
    norm = math.sqrt(mx * mx + my * my + mz * mz)
    if not (math.isfinite(norm) and norm > 0.0):
        return
    # the field in the inclination-corrected frame E' (its z is up)
    ix, iy, iz = _rotate(s, S_Q_GYR, mx, my, mz)
    ex, ey, ez = _rotate(s, S_Q_ACC, ix, iy, iz)
    horiz = math.sqrt(ex * ex + ey * ey)
    if horiz < 1e-9 * norm:
        return
    dip = math.atan2(ez, horiz)
    # reference field: the first samples set it, then it follows slowly while undisturbed
    if s[S_MAG_REF_N] < 0.5:
        s[S_MAG_NORM], s[S_MAG_DIP] = norm, dip
        s[S_MAG_REF_N] = 1.0
    ref_norm, ref_dip = s[S_MAG_NORM], s[S_MAG_DIP]
    disturbed = (
        abs(norm - ref_norm) > p[P_MAG_NORM_TH] * ref_norm or abs(dip - ref_dip) > p[P_MAG_DIP_TH]
    )
    if disturbed:
        # a field that stays different but steady becomes the new reference (the sensor moved
        # to a new place, or a magnet stays where it is), after P_MAG_NEW_T seconds
        cn, cd = s[S_CAND_NORM], s[S_CAND_DIP]
        if (
            s[S_CAND_T] > 0.0
            and abs(norm - cn) <= p[P_MAG_NORM_TH] * cn
            and abs(dip - cd) <= p[P_MAG_DIP_TH]
        ):
            s[S_CAND_T] += dt
            k = min(1.0, dt / 1.0)
            s[S_CAND_NORM] += k * (norm - cn)
            s[S_CAND_DIP] += k * (dip - cd)
        else:
            s[S_CAND_NORM], s[S_CAND_DIP], s[S_CAND_T] = norm, dip, dt
        if s[S_CAND_T] >= p[P_MAG_NEW_T]:
            s[S_MAG_NORM], s[S_MAG_DIP] = s[S_CAND_NORM], s[S_CAND_DIP]
            s[S_CAND_T] = 0.0
            disturbed = False
        else:
            s[S_MAG_DIST] = 1.0
            return
    s[S_MAG_DIST] = 0.0
    s[S_CAND_T] = 0.0
    n_ref = s[S_MAG_REF_N]
    k_ref = max(dt / p[P_TAU_MAG_REF], 1.0 / (n_ref + 1.0))
    s[S_MAG_NORM] += k_ref * (norm - ref_norm)
    s[S_MAG_DIP] += k_ref * (dip - ref_dip)
    s[S_MAG_REF_N] = n_ref + 1.0
    # heading: rotate E' about z by δ so that the field's horizontal part points north (+y)
    delta_meas = math.atan2(ex, ey)
    n = s[S_MAG_N]
    # first-order low-pass of the heading offset; the first samples average (gain 1/n) so that
    # the heading converges in about a second instead of τ_mag
    k = max(1.0 - math.exp(-dt / p[P_TAU_MAG]), 1.0 / (n + 1.0))
    step = k * _wrap(delta_meas - s[S_DELTA])
    s[S_DELTA] = _wrap(s[S_DELTA] + step)
    if n > 0.0 and dt > 0.0:
        # the heading correction is, like the inclination's, a drift the gyro bias caused:
        # about the world's vertical, seen in the body frame. Not during the fast start,
        # whose large steps are the initial heading, not a drift
        kb = p[P_K_BIAS_MAG]
        bx, by, bz = _body_from_level(s, 0.0, 0.0, step)
        s[S_BIAS] -= kb * bx
        s[S_BIAS + 1] -= kb * by
        s[S_BIAS + 2] -= kb * bz
    s[S_MAG_N] = n + 1.0


@jit
def _init(s: FloatArray, p: FloatArray, a: FloatArray, m: FloatArray) -> bool:
    ax, ay, az = a[0], a[1], a[2]
    na = math.sqrt(ax * ax + ay * ay + az * az)
    if not (math.isfinite(na) and na > 0.0):
        return False
    s[S_Q_GYR : S_Q_GYR + 4] = (1.0, 0.0, 0.0, 0.0)
    s[S_Q_ACC : S_Q_ACC + 4] = (1.0, 0.0, 0.0, 0.0)
    for j in range(3):
        s[S_LP_X1 + j] = a[j]
        s[S_LP_X2 + j] = a[j]
        s[S_LP_Y1 + j] = a[j]
        s[S_LP_Y2 + j] = a[j]
        s[S_REST_A + j] = a[j]
    _set_inclination(s, ax / na, ay / na, az / na)
    s[S_ACC_VAR] = 0.0
    s[S_INIT] = 1.0
    if p[P_USE_MAG] > 0.5:
        _mag_step(s, p, m, 0.0)
    return True


@jit
def attitude_step(
    s: FloatArray, p: FloatArray, g: FloatArray, a: FloatArray, m: FloatArray, dt: float
) -> None:
    """One sample: gyro ``g`` (rad/s), accelerometer ``a`` (m/s²), magnetometer ``m``.

    ``dt`` is the interval since the previous sample (s). The first sample with a usable
    accelerometer reading sets the state; a non-finite gyro skips the integration, a
    non-finite accelerometer or magnetometer skips its correction.
    """
    if s[S_INIT] < 0.5:
        _init(s, p, a, m)
        return
    gx, gy, gz = g[0], g[1], g[2]
    gyro_ok = math.isfinite(gx) and math.isfinite(gy) and math.isfinite(gz) and dt > 0.0
    if gyro_ok:
        # strapdown: q_I_body ← q_I_body ⊗ exp((g - b) dt)
        ox, oy, oz = gx - s[S_BIAS], gy - s[S_BIAS + 1], gz - s[S_BIAS + 2]
        rx, ry, rz = ox * dt, oy * dt, oz * dt
        theta = math.sqrt(rx * rx + ry * ry + rz * rz)
        if theta > 1e-12:
            c = math.cos(0.5 * theta)
            k = math.sin(0.5 * theta) / theta
            w0, x0, y0, z0 = s[0], s[1], s[2], s[3]
            dx, dy, dz = k * rx, k * ry, k * rz
            w = w0 * c - x0 * dx - y0 * dy - z0 * dz
            x = w0 * dx + x0 * c + y0 * dz - z0 * dy
            y = w0 * dy - x0 * dz + y0 * c + z0 * dx
            z = w0 * dz + x0 * dy - y0 * dx + z0 * c
            n = math.sqrt(w * w + x * x + y * y + z * z)
            s[0], s[1], s[2], s[3] = w / n, x / n, y / n, z / n
    if not gyro_ok:
        return
    ax, ay, az = a[0], a[1], a[2]
    na = math.sqrt(ax * ax + ay * ay + az * az)
    if math.isfinite(na) and na > 0.0:
        # rest detection: gyro and accelerometer stay near their own low-pass for a while
        kr = 1.0 - math.exp(-dt / p[P_TAU_REST_LP])
        dg = 0.0
        da = 0.0
        for j in range(3):
            s[S_REST_G + j] += kr * (g[j] - s[S_REST_G + j])
            s[S_REST_A + j] += kr * (a[j] - s[S_REST_A + j])
            dg += (g[j] - s[S_REST_G + j]) ** 2
            da += (a[j] - s[S_REST_A + j]) ** 2
        if dg < p[P_REST_GYR] ** 2 and da < p[P_REST_ACC] ** 2:
            s[S_REST_T] += dt
        else:
            s[S_REST_T] = 0.0
        at_rest = s[S_REST_T] >= p[P_REST_T]
        s[S_REST] = 1.0 if at_rest else 0.0
        # accelerometer disturbance: low-pass of (|a| - g)²
        kv = 1.0 - math.exp(-dt / p[P_TAU_ACC_VAR])
        s[S_ACC_VAR] += kv * ((na - p[P_GRAVITY]) ** 2 - s[S_ACC_VAR])
        # the accelerometer in the almost inertial frame I, where linear accelerations average
        # out over the low-pass (a velocity change) while gravity stays: second-order
        # Butterworth with cut-off √2 / (2π τ)
        ix, iy, iz = _rotate(s, S_Q_GYR, ax, ay, az)
        # accelerometer disturbance gating: the more |a| departs from g (linear accelerations,
        # vibration), the longer the low-pass averages; a quiet accelerometer keeps the short
        # τ that corrects the gyro's scale and axis errors quickly
        tau = p[P_TAU_ACC] * (1.0 + s[S_ACC_VAR] / p[P_ACC_DIST_REF])
        fc = _SQRT2 / (2.0 * math.pi * tau)
        cc = math.tan(math.pi * fc * dt)
        d = cc * cc + _SQRT2 * cc + 1.0
        b0 = cc * cc / d
        b1 = 2.0 * b0
        a1 = 2.0 * (cc * cc - 1.0) / d
        a2 = (1.0 - _SQRT2 * cc + cc * cc) / d
        xin = (ix, iy, iz)
        for j in range(3):
            y = (
                b0 * xin[j]
                + b1 * s[S_LP_X1 + j]
                + b0 * s[S_LP_X2 + j]
                - a1 * s[S_LP_Y1 + j]
                - a2 * s[S_LP_Y2 + j]
            )
            s[S_LP_X2 + j] = s[S_LP_X1 + j]
            s[S_LP_X1 + j] = xin[j]
            s[S_LP_Y2 + j] = s[S_LP_Y1 + j]
            s[S_LP_Y1 + j] = y
        fx, fy, fz = _rotate(s, S_Q_ACC, s[S_LP_Y1], s[S_LP_Y1 + 1], s[S_LP_Y1 + 2])
        nf = math.sqrt(fx * fx + fy * fy + fz * fz)
        if nf > 0.0:
            vx, vy, vz = fx / nf, fy / nf, fz / nf
            _set_inclination(s, vx, vy, vz)
            # the correction just applied (rotation vector in E', ≈ (v_y, -v_x, 0)) is the drift
            # the gyro bias caused: integrate it, in the body frame, into the bias estimate
            w = math.sqrt(max(0.5 * (1.0 + vz), 1e-12))
            cx, cy = vy / w, -vx / w
            bx, by, bz = _body_from_level(s, cx, cy, 0.0)
            if at_rest:
                # at rest the gyro's low-pass is the bias itself
                kb = 1.0 - math.exp(-dt / p[P_TAU_REST_BIAS])
                for j in range(3):
                    s[S_BIAS + j] += kb * (s[S_REST_G + j] - s[S_BIAS + j])
            else:
                kb = p[P_K_BIAS]
                s[S_BIAS] -= kb * bx
                s[S_BIAS + 1] -= kb * by
                s[S_BIAS + 2] -= kb * bz
            nb = math.sqrt(s[S_BIAS] ** 2 + s[S_BIAS + 1] ** 2 + s[S_BIAS + 2] ** 2)
            if nb > p[P_BIAS_MAX]:
                for j in range(3):
                    s[S_BIAS + j] *= p[P_BIAS_MAX] / nb
    if p[P_USE_MAG] > 0.5:
        _mag_step(s, p, m, dt)


@jit
def attitude_update(
    s: FloatArray,
    p: FloatArray,
    g: FloatArray,
    a: FloatArray,
    m: FloatArray,
    dt: float,
    q_out: FloatArray,
) -> None:
    """:func:`attitude_step` then :func:`attitude_output`: one dispatch per live sample."""
    attitude_step(s, p, g, a, m, dt)
    attitude_output(s, q_out)


@jit
def attitude_batch(
    s: FloatArray,
    p: FloatArray,
    gyr: FloatArray,
    acc: FloatArray,
    mag: FloatArray,
    dts: FloatArray,
    Q: FloatArray,
    B: FloatArray,
    acc_var: FloatArray,
) -> None:
    """Runs :func:`attitude_step` over N samples; row k of Q (N, 4), B (N, 3), acc_var (N,)."""
    for k in range(gyr.shape[0]):
        attitude_step(s, p, gyr[k], acc[k], mag[k], dts[k])
        attitude_output(s, Q[k])
        B[k, 0] = s[S_BIAS]
        B[k, 1] = s[S_BIAS + 1]
        B[k, 2] = s[S_BIAS + 2]
        acc_var[k] = s[S_ACC_VAR]
