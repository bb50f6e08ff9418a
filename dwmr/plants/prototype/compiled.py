"""The inner-loop kernel compiled with numba (the optional extra `fast`): `kernel.run_ticks`'s ticks
in machine code, calling MuJoCo's C `mj_step` directly on the model's and data's raw pointers.

`kernel.run_ticks` stays the readable definition and this copy's oracle: the same operations on
the same float64 values in the same order (no fastmath, so LLVM neither reorders nor fuses them),
and MuJoCo's own `mj_step` from the library the `mujoco` package loaded, so a run gives the same
signals and traces bit for bit (tests/test_compiled_kernel.py compares them with np.array_equal,
nominal, at T = 0.005 s, with every in-hold fault, under the MPC and with idealised friction).

What differs is only where the state lives: the loop state, the encoders' missed-count state and
the sample's sums are small numpy arrays the compiled function updates in place. The missed
counts' geometric gaps are drawn by the same numpy streams in the same chunks as
`injection.FaultyEncoder`; the compiled function stops before an encoder read that could need
more gaps than it holds, and resumes there once the next chunk is appended (a stream's values do
not depend on when its chunks are drawn).

Compiling takes about a second on first use in a process; numba caches the machine code on disk
(`cache=True`: next to this file, or in NUMBA_CACHE_DIR), so later processes load it instead.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numba  # first: without the `fast` extra this is the ImportError the plant reports
import llvmlite.binding
import mujoco
import numpy as np
from numba import types

from dwmr.plants.prototype.friction import StribeckFriction
from dwmr.plants.prototype.injection import FaultInjection
from dwmr.plants.prototype.kernel import KernelConstants, Segment, TickSums, TraceBuffer

# float state: speed estimates, integrators, previous estimates, odometry pose, voltage sums
WR, WL, IR, IL, PWR, PWL, OX, OY, OTH, SUM_VR, SUM_VL = range(11)
# int state: speed window slot, counts at the last odometry update, last reads, saturated ticks,
# trace rows, ticks since the last trace row
J, PCR, PCL, CR, CL, NSAT, ROW, CNT = range(8)
# per encoder (row 0 right, 1 left): last true count, travel, travel of the next miss, lost counts,
# next gap's index
PQ, TRAV, MISS, LOST, IG = range(5)
DONE = -1


def _mujoco_library() -> Path:
    """The libmujoco the `mujoco` package ships and has loaded (the bindings' own engine)."""
    found = sorted(Path(mujoco.__file__).parent.glob("libmujoco.so*")) + \
        sorted(Path(mujoco.__file__).parent.glob("libmujoco*.dylib"))
    if not found:
        raise RuntimeError(f"the compiled kernel needs the mujoco package's own shared library; none in "
                           f"{Path(mujoco.__file__).parent}")
    return found[0]


# mj_step by its symbol, resolved when the machine code is linked (also when loaded from the
# cache): the library is the one the bindings loaded, so a call steps their MjModel/MjData in place
llvmlite.binding.load_library_permanently(str(_mujoco_library()))
mj_step = types.ExternalFunction("mj_step", types.void(types.uintp, types.uintp))
floor, exp, sin, cos = math.floor, math.exp, math.sin, math.cos


@numba.njit(cache=True)
def _read_with_misses(enc, e, x, gaps):
    """FaultyEncoder.read's missed counts for encoder e at motor angle x (counts)."""
    q = floor(x)
    dq = q - enc[e, PQ]
    if dq:
        enc[e, PQ] = q
        enc[e, TRAV] += dq if dq > 0 else -dq
        while enc[e, TRAV] >= enc[e, MISS]:
            enc[e, LOST] += 1 if dq > 0 else -1
            enc[e, MISS] += gaps[enc[e, IG]]
            enc[e, IG] += 1


@numba.njit(cache=True, inline="always")
def _pid(sp, w, integ, prev_w, ff, kp, kidt, kd_dt, derivative, band, nband, vmax, vmin):
    """One wheel's PID + feed-forward with conditional-integration anti-windup and saturation, as
    kernel.run_ticks writes it for each wheel: (volts, integrator, previous speed, saturated)."""
    e = sp - w
    integ_new = integ + kidt * e if nband < e < band else integ
    v = ff + kp * e + integ_new
    if derivative:
        v -= kd_dt * (w - prev_w)
        prev_w = w
    sat = False
    if v > vmax:
        v = vmax
        sat = True
        if e <= 0.0:
            integ = integ_new
    elif v < vmin:
        v = vmin
        sat = True
        if e >= 0.0:
            integ = integ_new
    else:
        integ = integ_new
    return v, integ, prev_w, sat


@numba.njit(cache=True, inline="always")
def _stribeck(floss, dof, w, hot, fc, drop, ivs, vcut, nvcut):
    """StribeckFriction.apply for one wheel, as kernel.run_ticks writes it: returns whether its
    level is raised above Coulomb."""
    if nvcut < w < vcut:
        x = w * ivs
        floss[dof] = fc + drop * exp(-x * x)
        return True
    if hot:
        floss[dof] = fc
    return False


@numba.njit(cache=True)
def _ticks(m_ptr, d_ptr, qp, qv, ctrl, floss, ip, fp, seg, fs, st, ring, flat, noise, enc, gaps_r, gaps_l,
           start, resume):
    """kernel.run_ticks from tick `start` (resume: its step is done, its encoder read is not) on
    the arrays of CompiledKernel; DONE, or the tick whose read waits for more missed-count gaps."""
    qr, ql, cr_i, cl_i, dvr, dvl, W, every, nq, stick, derivative, faulty, missing = (
        ip[0], ip[1], ip[2], ip[3], ip[4], ip[5], ip[6], ip[7], ip[8], ip[9] != 0, ip[10] != 0, ip[11] != 0,
        ip[12] != 0)
    kc, k_speed, kp, kidt, kd_dt, vmax, band, ks, ksd, kth, kthd = (
        fp[0], fp[1], fp[2], fp[3], fp[4], fp[5], fp[6], fp[7], fp[8], fp[9], fp[10])
    fc_r, fc_l, drop_r, drop_l, ivs_r, ivs_l, vcut_r, vcut_l = (
        fp[11], fp[12], fp[13], fp[14], fp[15], fp[16], fp[17], fp[18])
    vmin = -vmax
    nband = -band
    nvcut_r = -vcut_r
    nvcut_l = -vcut_l
    hot_r = stick and floss[dvr] != fc_r
    hot_l = stick and floss[dvl] != fc_l
    wr, wl, ir, il, pwr, pwl = fs[WR], fs[WL], fs[IR], fs[IL], fs[PWR], fs[PWL]
    ox, oy, oth, sum_vr, sum_vl = fs[OX], fs[OY], fs[OTH], fs[SUM_VR], fs[SUM_VL]
    j, pcr, pcl, cr, cl = st[J], st[PCR], st[PCL], st[CR], st[CL]
    nsat, row, cnt = st[NSAT], st[ROW], st[CNT]
    off = row * (nq + 2)
    stop = DONE
    for k in range(seg.shape[0]):
        sp_r, sp_l, ff_r, ff_l = seg[k, 0], seg[k, 1], seg[k, 2], seg[k, 3]
        i1 = int(seg[k, 5])
        if i1 <= start:
            continue
        i0 = max(int(seg[k, 4]), start)
        for i in range(i0, i1):
            if not (resume and i == start):  # a resumed tick has stepped: its read is pending
                vr, ir, pwr, sat_r = _pid(sp_r, wr, ir, pwr, ff_r, kp, kidt, kd_dt, derivative, band, nband, vmax, vmin)
                vl, il, pwl, sat_l = _pid(sp_l, wl, il, pwl, ff_l, kp, kidt, kd_dt, derivative, band, nband, vmax, vmin)
                sat = sat_r or sat_l
                ctrl[cr_i] = vr
                ctrl[cl_i] = vl
                if stick:
                    hot_r = _stribeck(floss, dvr, qv[dvr], hot_r, fc_r, drop_r, ivs_r, vcut_r, nvcut_r)
                    hot_l = _stribeck(floss, dvl, qv[dvl], hot_l, fc_l, drop_l, ivs_l, vcut_l, nvcut_l)
                mj_step(m_ptr, d_ptr)
                sum_vr += vr
                sum_vl += vl
                if sat:
                    nsat += 1
                cnt += 1
                if cnt == every:
                    cnt = 0
                    for a in range(nq):
                        flat[off + a] = qp[a]
                    off += nq
                    flat[off] = vr
                    flat[off + 1] = vl
                    off += 2
                    row += 1
            if faulty:
                xr = qp[qr] * kc
                xl = qp[ql] * kc
                if missing:  # FaultyEncoder.read, once its gaps cover the travel of this read
                    if (gaps_r.shape[0] - enc[0, IG] < abs(floor(xr) - enc[0, PQ])
                            or gaps_l.shape[0] - enc[1, IG] < abs(floor(xl) - enc[1, PQ])):
                        stop = i
                        break
                    _read_with_misses(enc, 0, xr, gaps_r)
                    _read_with_misses(enc, 1, xl, gaps_l)
                cr = floor(xr + noise[0, i]) - enc[0, LOST]
                cl = floor(xl + noise[1, i]) - enc[1, LOST]
            else:
                cr = floor(qp[qr] * kc)
                cl = floor(qp[ql] * kc)
            wr = (cr - ring[0, j]) * k_speed
            wl = (cl - ring[1, j]) * k_speed
            ring[0, j] = cr
            ring[1, j] = cl
            j += 1
            if j == W:
                j = 0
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
        if stop != DONE:
            break
    fs[WR], fs[WL], fs[IR], fs[IL], fs[PWR], fs[PWL] = wr, wl, ir, il, pwr, pwl
    fs[OX], fs[OY], fs[OTH], fs[SUM_VR], fs[SUM_VL] = ox, oy, oth, sum_vr, sum_vl
    st[J], st[PCR], st[PCL], st[CR], st[CL] = j, pcr, pcl, cr, cl
    st[NSAT], st[ROW], st[CNT] = nsat, row, cnt
    return stop


class CompiledKernel:
    """One plant's compiled ticks: the kernel's constants and the loop state as arrays.

    Built once per plant; `reset` starts the loop state at rest, `run` runs one hold's segments
    and returns its TickSums. The pose and the last odometry counts read as `LoopState`'s
    (ox, oy, oth, pcr, pcl)."""

    def __init__(self, m: mujoco.MjModel, d: mujoco.MjData, wheel_qpos: tuple[int, int],
                 motor_ctrl: tuple[int, int], c: KernelConstants, trace: TraceBuffer,
                 injection: FaultInjection, friction: StribeckFriction | None):
        self.m, self.d = m, d  # kept alive: the function steps them through their addresses
        self._ptrs = (m._address, d._address)
        self._views = (d.qpos, d.qvel, d.ctrl, m.dof_frictionloss)
        self.trace, self.injection = trace, injection
        stick = friction is not None
        dofs = friction.dofs if stick else (0, 0)
        self._ip = np.array([*wheel_qpos, *motor_ctrl, *dofs, c.window, trace.every, trace.nq, stick,
                             c.kd_dt != 0.0, injection.encoders_on, injection.faults.missed_count_prob > 0],
                            dtype=np.int64)
        per_dof = ((friction.coulomb, friction.drop, friction.inv_speed, friction.cutoff_speed) if stick
                   else ((0.0, 0.0),) * 4)
        self._fp = np.array([c.counts_per_rad, c.k_speed, c.kp, c.kidt, c.kd_dt, c.vmax, c.band, c.ks, c.ksd,
                             c.kth, c.kthd, *(v for pair in per_dof for v in pair)], dtype=np.float64)
        self._fs = np.zeros(11)
        self._st = np.zeros(8, dtype=np.int64)
        self._ring = np.zeros((2, c.window), dtype=np.int64)
        self._flat = trace.buf.reshape(-1)  # a view: rows land in the TraceBuffer
        self._enc = np.zeros((2, 5), dtype=np.int64)
        self._gaps = [np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)]
        self._no_noise = np.zeros((2, injection.ticks))

    def reset(self, cr: int, cl: int, pose: Sequence[float]) -> None:
        """At rest with the reads (cr, cl) at pose (LoopState's start); the encoders' missed-count
        state taken over from the injection's FaultyEncoders after their read at reset."""
        fs, st = self._fs, self._st
        fs[:] = 0.0
        fs[OX], fs[OY], fs[OTH] = pose
        st[:] = 0
        st[J] = 1 % self._ring.shape[1]
        st[PCR], st[PCL], st[CR], st[CL] = cr, cl, cr, cl
        self._ring[0], self._ring[1] = cr, cl
        inj = self.injection
        if inj.encoders_on and inj.faults.missed_count_prob > 0:
            for e, fe in enumerate(inj.encoders):
                self._enc[e] = (fe.pq, fe.trav, fe.miss, fe.lost, 0)
                self._gaps[e] = np.array(fe.gaps[fe.ig:], dtype=np.int64)

    # what plant.hold reads of the loop state
    ox = property(lambda self: float(self._fs[OX]))
    oy = property(lambda self: float(self._fs[OY]))
    oth = property(lambda self: float(self._fs[OTH]))
    pcr = property(lambda self: int(self._st[PCR]))
    pcl = property(lambda self: int(self._st[PCL]))
    lost = property(lambda self: self._enc[:, LOST].copy(), doc="(right, left) missed counts so far")

    def run(self, segments: Sequence[Segment]) -> TickSums:
        """One hold: the ticks of `segments`, the trace written into the plant's TraceBuffer."""
        fs, st = self._fs, self._st
        fs[SUM_VR] = fs[SUM_VL] = 0.0
        st[NSAT] = st[ROW] = st[CNT] = 0
        seg = np.array(segments, dtype=np.float64)
        inj = self.injection
        noise = inj.encoder_noise() if inj.encoders_on else self._no_noise
        gaps = self._gaps
        start, resume = 0, False
        while True:
            stop = _ticks(*self._ptrs, *self._views, self._ip, self._fp, seg, fs, st, self._ring, self._flat,
                          noise, self._enc, gaps[0], gaps[1], start, resume)
            if stop == DONE:
                break
            # the read of tick `stop` may need more gaps than either encoder holds: its next chunk
            for e, fe in enumerate(inj.encoders):
                gaps[e] = np.concatenate((gaps[e][self._enc[e, IG]:], fe.draw_chunk()))
                self._enc[e, IG] = 0
            start, resume = stop, True
        return TickSums(float(fs[SUM_VR]), float(fs[SUM_VL]), int(st[NSAT]), int(st[ROW]), int(st[CR]),
                        int(st[CL]))

