"""The inner-loop kernel: the 1 kHz ticks of one hold, on plain Python floats.

Each tick computes the two PIDs from the latest speed estimates, writes the two voltages (and,
with stiction, each wheel's friction level from its speed: `friction.py`), calls
`mujoco.mj_step` once, then reads the encoders of the new state (quantised motor-shaft angle) and
updates the speed estimates and the odometry, so that the last tick's read is the sample
instant's. This is the arithmetic of `inner_loop.py` (encoder_counts, SpeedEstimator, WheelPID)
and `odometry.py` (Odometry) inlined on plain floats, in the same order, for speed (`dwmr
bench`); tests/test_inner_loop.py replays the plant's ticks through those classes, nominal and
with every fault that acts inside a hold.

The kernel knows nothing of faults beyond what `injection.py` hands it: segments of setpoints
(an actuation delay splits a sample in two) and, when encoder faults are on, the two encoder
read functions with their per-tick noise (a branch on a local bool when off).
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from dwmr.plants.prototype.friction import StribeckFriction
from dwmr.plants.prototype.inner_loop import TWO_PI, InnerLoopParams
from dwmr.plants.prototype.odometry import odometry_scales

# (setpoint right, setpoint left, feed-forward right, feed-forward left, first tick, end tick)
Segment = tuple[float, float, float, float, int, int]
# (read right, read left, noise right per tick, noise left per tick): faulty encoders
EncoderReads = tuple[Callable[[float, float], int], Callable[[float, float], int], list[float], list[float]]


@dataclass(frozen=True)
class KernelConstants:
    """The constants of the ticks, derived once per plant.

    count_per_motor_rad: encoder counts per radian of the *simulated* wheel (simulated gear x
        counts per motor revolution / 2 pi): the encoders count the simulated shaft.
    The rest are the controller's (nominal gear, r, l): speed scale, PID gains per tick, voltage
    limit, integral band, odometry scales (dwmr.plants.prototype.odometry.odometry_scales: the
    odometry's radii and separation, calibrated or nominal).
    """

    counts_per_rad: float
    window: int
    k_speed: float
    kp: float
    kidt: float
    kd_dt: float
    vmax: float
    band: float
    ks: float
    ksd: float
    kth: float
    kthd: float

    @classmethod
    def of(cls, loop: InnerLoopParams, simulated_gear: float, dt: float) -> KernelConstants:
        cpw = loop.counts_per_wheel_rad
        W = loop.speed_window
        return cls(
            counts_per_rad=simulated_gear * loop.counts_per_rev / TWO_PI,
            window=W,
            k_speed=1.0 / (cpw * W * dt),
            kp=loop.kp,
            kidt=loop.ki * dt,
            kd_dt=loop.kd / dt,
            vmax=loop.motor.v_max,
            band=loop.integral_band,
            **dict(zip(("ks", "ksd", "kth", "kthd"), odometry_scales(*loop.geometry, cpw))),
        )


class LoopState:
    """What the inner loop carries from tick to tick and from sample to sample.

    ring_r, ring_l, j: the speed window's counts and its next slot; wr, wl: speed estimates;
    pcr, pcl: counts at the last odometry update; ir, il: integrators; pwr, pwl: the previous
    speed estimates (derivative on the measurement); ox, oy, oth: odometry pose.
    """

    __slots__ = ("ring_r", "ring_l", "j", "wr", "wl", "pcr", "pcl", "ir", "il", "pwr", "pwl", "ox", "oy", "oth")

    def __init__(self, cr: int, cl: int, window: int, pose: Sequence[float]):
        """At rest: the read at the start is the first entry of the speed window (estimate 0)."""
        self.ring_r = [cr] * window
        self.ring_l = [cl] * window
        self.j = 1 % window
        self.wr = self.wl = 0.0
        self.pcr, self.pcl = cr, cl
        self.ir = self.il = 0.0
        self.pwr = self.pwl = 0.0
        self.ox, self.oy, self.oth = pose


class TraceBuffer:
    """Room for one sample's true motion: every `every` ticks a row of the qpos (nq values) and
    the two commanded voltages, written through a flat memoryview (a slice copy for the qpos,
    ~1/3 of a numpy row store; a float store for each voltage, ~1/2 of numpy's)."""

    def __init__(self, ticks: int, every: int, nq: int):
        self.every = every
        self.nq = nq
        self.rows = -(-ticks // every)
        self.buf = np.empty((self.rows, nq + 2))
        self.flat = memoryview(self.buf.reshape(-1))

    def q(self, rows: int) -> np.ndarray:
        """The first `rows` rows' qpos (a view)."""
        return self.buf[:rows, :self.nq]

    def voltages(self, rows: int) -> np.ndarray:
        """The first `rows` rows' (right, left) commanded voltages (a view)."""
        return self.buf[:rows, self.nq:]


@dataclass(frozen=True)
class TickSums:
    """What the ticks of one hold add up to: summed commanded voltages, saturated ticks, trace rows
    written, and the last encoder reads."""

    sum_vr: float
    sum_vl: float
    saturated: int
    rows: int
    cr: int
    cl: int


def run_ticks(
    m: mujoco.MjModel,
    d: mujoco.MjData,
    wheel_qpos: tuple[int, int],
    motor_ctrl: tuple[int, int],
    c: KernelConstants,
    s: LoopState,
    segments: Sequence[Segment],
    trace: TraceBuffer,
    encoders: EncoderReads | None = None,
    friction: StribeckFriction | None = None,
) -> TickSums:
    """Run the ticks of `segments` on (m, d), advancing `s`; the trace is written into `trace`.
    With `friction`, each wheel's frictionloss is rewritten from its speed before every step."""
    step = mujoco.mj_step
    qp, ctrl = memoryview(d.qpos), memoryview(d.ctrl)  # index to plain floats, no numpy scalars
    stick = friction is not None
    if stick:
        qv, floss = memoryview(d.qvel), memoryview(m.dof_frictionloss)
        dvr, dvl = friction.dofs
        (fc_r, fc_l), (drop_r, drop_l) = friction.coulomb, friction.drop
        (ivs_r, ivs_l), (vcut_r, vcut_l) = friction.inv_speed, friction.cutoff_speed
        nvcut_r, nvcut_l = -vcut_r, -vcut_l
        exp = math.exp
        # whether a wheel's level differs from Coulomb (it is rewritten only while it does)
        hot_r = floss[dvr] != fc_r
        hot_l = floss[dvl] != fc_l
    qr, ql = wheel_qpos
    cr_i, cl_i = motor_ctrl
    floor, cos, sin = math.floor, math.cos, math.sin
    kc, W, k_speed = c.counts_per_rad, c.window, c.k_speed
    kp, kidt, kd_dt = c.kp, c.kidt, c.kd_dt
    vmax = c.vmax
    vmin = -vmax
    band = c.band
    nband = -band
    derivative = kd_dt != 0.0  # without it the D term and its memory are skipped (x - 0 == x)
    ks, ksd, kth, kthd = c.ks, c.ksd, c.kth, c.kthd
    enc = encoders is not None
    if enc:
        enc_r, enc_l, nz_r, nz_l = encoders
    ring_r, ring_l, j = s.ring_r, s.ring_l, s.j
    pcr, pcl = s.pcr, s.pcl
    cr, cl = pcr, pcl
    ir, il, pwr, pwl = s.ir, s.il, s.pwr, s.pwl
    wr, wl = s.wr, s.wl
    ox, oy, oth = s.ox, s.oy, s.oth
    every = trace.every
    flat, nq = trace.flat, trace.nq
    off = 0
    sum_vr = sum_vl = 0.0
    nsat = 0
    row = 0
    cnt = 0

    for sp_r, sp_l, ff_r, ff_l, i0, i1 in segments:
        for i in range(i0, i1):
            # PID + feed-forward, conditional-integration anti-windup, saturation
            sat = False
            er = sp_r - wr
            ir_new = ir + kidt * er if nband < er < band else ir
            vr = ff_r + kp * er + ir_new
            if derivative:
                vr -= kd_dt * (wr - pwr)
                pwr = wr
            if vr > vmax:
                vr = vmax
                sat = True
                if er <= 0.0:
                    ir = ir_new
            elif vr < vmin:
                vr = vmin
                sat = True
                if er >= 0.0:
                    ir = ir_new
            else:
                ir = ir_new
            el = sp_l - wl
            il_new = il + kidt * el if nband < el < band else il
            vl = ff_l + kp * el + il_new
            if derivative:
                vl -= kd_dt * (wl - pwl)
                pwl = wl
            if vl > vmax:
                vl = vmax
                sat = True
                if el <= 0.0:
                    il = il_new
            elif vl < vmin:
                vl = vmin
                sat = True
                if el >= 0.0:
                    il = il_new
            else:
                il = il_new
            ctrl[cr_i] = vr
            ctrl[cl_i] = vl
            if stick:  # StribeckFriction.apply: each wheel's level from its speed
                w = qv[dvr]
                if nvcut_r < w < vcut_r:
                    x = w * ivs_r
                    floss[dvr] = fc_r + drop_r * exp(-x * x)
                    hot_r = True
                elif hot_r:
                    floss[dvr] = fc_r
                    hot_r = False
                w = qv[dvl]
                if nvcut_l < w < vcut_l:
                    x = w * ivs_l
                    floss[dvl] = fc_l + drop_l * exp(-x * x)
                    hot_l = True
                elif hot_l:
                    floss[dvl] = fc_l
                    hot_l = False
            step(m, d)
            sum_vr += vr
            sum_vl += vl
            if sat:
                nsat += 1
            cnt += 1
            if cnt == every:
                cnt = 0
                flat[off:off + nq] = qp
                off += nq
                flat[off] = vr
                flat[off + 1] = vl
                off += 2
                row += 1
            # encoders: quantised motor-shaft angle of the new state
            if enc:
                cr = enc_r(qp[qr] * kc, nz_r[i])
                cl = enc_l(qp[ql] * kc, nz_l[i])
            else:
                cr = floor(qp[qr] * kc)
                cl = floor(qp[ql] * kc)
            # wheel speed from counts over the window
            wr = (cr - ring_r[j]) * k_speed
            wl = (cl - ring_l[j]) * k_speed
            ring_r[j] = cr
            ring_l[j] = cl
            j += 1
            if j == W:
                j = 0
            # odometry: exact arc per increment
            dr = cr - pcr
            dl = cl - pcl
            if dr or dl:
                total = dr + dl
                diff = dr - dl
                ds = ks * total + ksd * diff
                h = 0.5 * (kth * diff + kthd * total)
                if h:
                    ds *= sin(h) / h
                    g = oth + h
                    ox += ds * cos(g)
                    oy += ds * sin(g)
                    oth += h + h
                else:
                    ox += ds * cos(oth)
                    oy += ds * sin(oth)
                pcr = cr
                pcl = cl

    s.pcr, s.pcl = pcr, pcl
    s.j = j
    s.ir, s.il, s.pwr, s.pwl = ir, il, pwr, pwl
    s.wr, s.wl = wr, wl
    s.ox, s.oy, s.oth = ox, oy, oth
    return TickSums(sum_vr, sum_vl, nsat, row, cr, cl)
