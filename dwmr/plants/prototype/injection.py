"""Fault injection inside a hold: what `Faults` does once the model is compiled.

The faults that change the robot or the scene act before compilation (`Faults.model_params`,
`Faults.edit_mjcf`). The rest act here, each off unless its fault is on:
  actuation delay - a sample is split into two segments of the same kernel: the previous
      sample's setpoints and feed-forward for the first delay_s / timestep ticks, then the new;
  battery sag - once per sample, the motors' voltage gain is scaled by V_batt(mid-sample) / the
      controller's nominal v_max (the command is a PWM duty of v_max);
  encoder noise and missed counts - the encoder reads go through `FaultyEncoder`, with the
      reading noise pregenerated per sample in one vectorised call.
Random faults draw from one numpy stream each, spawned from `Faults.seed` and restarted at every
reset, so a run is a function of its seed.
"""
from __future__ import annotations

import math

import numpy as np

from dwmr.plants.prototype.faults import Faults
from dwmr.plants.prototype.kernel import EncoderReads, Segment


MISS_CHUNK = 4096  # missed-count gaps drawn at a time


class FaultyEncoder:
    """One encoder with reading noise and missed counts (only used when either is on).

    read(x, noise): x = motor angle in counts (angle * counts / rad). The true motion is counted
    as q = floor(x); every count q passes through (either way) is missed with probability p, and
    a missed count is lost for good (`lost`, signed by the direction it was missed in). The
    reading is floor(x + noise) - lost. Misses are drawn as geometric gaps between missed
    counts, pregenerated in vectorised chunks of the count stream.
    """

    __slots__ = ("p", "rng", "chunk", "gaps", "ig", "pq", "trav", "miss", "lost")

    def __init__(self, p: float, rng: np.random.Generator, q0: int, chunk: int = MISS_CHUNK):
        self.p, self.rng, self.chunk = p, rng, chunk
        self.gaps: list[int] = []
        self.ig = 0
        self.pq = q0
        self.trav = 0
        self.lost = 0
        self.miss = self._next_gap() if p > 0 else math.inf  # travel at which the next miss falls

    def _next_gap(self) -> int:
        if self.ig == len(self.gaps):
            self.gaps = self.draw_chunk().tolist()
            self.ig = 0
        g = self.gaps[self.ig]
        self.ig += 1
        return g

    def draw_chunk(self) -> np.ndarray:
        """The stream's next `chunk` gaps (counts of travel from one miss to the next)."""
        return self.rng.geometric(self.p, size=self.chunk)

    def read(self, x: float, noise: float) -> int:
        q = math.floor(x)
        dq = q - self.pq
        if dq:
            self.pq = q
            self.trav += dq if dq > 0 else -dq
            while self.trav >= self.miss:
                self.lost += 1 if dq > 0 else -1
                self.miss += self._next_gap()
        return math.floor(x + noise) - self.lost


class FaultInjection:
    """The in-hold faults of one plant: `ticks` per sample of `dt` seconds, nominal voltage v_max."""

    def __init__(self, faults: Faults, ticks: int, dt: float, v_max: float):
        self.faults = faults
        self.ticks, self.dt, self.v_max = ticks, dt, v_max
        self.T = T = ticks * dt
        nd = round(faults.delay_s / dt)
        if abs(nd * dt - faults.delay_s) > 1e-9 or nd > ticks:
            raise ValueError(f"delay_s must be a multiple of the timestep {dt} s in [0, T = {T}] s, "
                             f"got {faults.delay_s}")
        self.delay_ticks = nd
        self.encoders_on = faults.encoder_faulty
        self.battery_on = faults.battery_faulty
        self._prev: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def reset(self, x_right: float, x_left: float) -> tuple[int, int]:
        """Restart every stream at the robot's reset; the encoder reads at motor angles x (counts)."""
        cr, cl = math.floor(x_right), math.floor(x_left)
        self._prev = (0.0, 0.0, 0.0, 0.0)  # (sp_r, sp_l, ff_r, ff_l) in force before the delay
        if self.encoders_on:
            f = self.faults
            s_noise, s_miss_r, s_miss_l = np.random.SeedSequence(f.seed).spawn(3)
            self._noise_rng = np.random.default_rng(s_noise)
            self._enc_r = FaultyEncoder(f.missed_count_prob, np.random.default_rng(s_miss_r), cr, MISS_CHUNK)
            self._enc_l = FaultyEncoder(f.missed_count_prob, np.random.default_rng(s_miss_l), cl, MISS_CHUNK)
            nr, nl = self._draw_noise(1)[:, 0].tolist()
            cr = self._enc_r.read(x_right, nr)
            cl = self._enc_l.read(x_left, nl)
        return cr, cl

    def segments(self, sp_r: float, sp_l: float, ff_r: float, ff_l: float) -> tuple[Segment, ...]:
        """The sample's segments (setpoints, feed-forward, first tick, end tick)."""
        new = (sp_r, sp_l, ff_r, ff_l)
        prev, self._prev = self._prev, new
        nd, n = self.delay_ticks, self.ticks
        if nd:
            return ((*prev, 0, nd), (*new, nd, n))
        return ((*new, 0, n),)

    def battery_scale(self, t0: float) -> float:
        """Applied / commanded voltage over the sample starting at t0 (1.0 without battery sag)."""
        if not self.battery_on:
            return 1.0
        return self.faults.battery_v(t0 + 0.5 * self.T) / self.v_max

    def encoder_reads(self) -> EncoderReads | None:
        """This sample's faulty encoder reads and noise, or None when the encoders are ideal."""
        if not self.encoders_on:
            return None
        nz = self.encoder_noise()
        return self._enc_r.read, self._enc_l.read, nz[0].tolist(), nz[1].tolist()

    @property
    def encoders(self) -> tuple[FaultyEncoder, FaultyEncoder]:
        """The (right, left) faulty encoders of the run since the last reset."""
        return self._enc_r, self._enc_l

    def encoder_noise(self) -> np.ndarray:
        """This sample's reading noise, (2, ticks) counts (rows right, left); zeros without it."""
        return self._draw_noise(self.ticks)

    def _draw_noise(self, k: int) -> np.ndarray:
        """k encoder-noise values per wheel (counts), in one vectorised call."""
        sigma = self.faults.encoder_noise_counts
        if sigma == 0:
            return np.zeros((2, k))
        return self._noise_rng.normal(0.0, sigma, size=(2, k))
