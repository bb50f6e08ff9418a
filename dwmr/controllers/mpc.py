"""Linear time-varying model predictive control on the exact discrete model (eqs. 5-6), linearised
along the reference, with wheel-speed limits (in the line of Kuhne, Lages, Gomes da Silva,
"Model predictive control of a mobile robot using linearization", Mechatronics and Robotics 2004,
and Klancar, Skrjanc, "Tracking-error model-based predictive control for mobile robots in real
time", Robotics and Autonomous Systems 55, 2007; here with the exact model instead of Euler's).

Model. x[k+1] = f(x[k], u[k]) is eq. 6 (`dwmr.model.kinematics.step_exact`). The reference's poses are
f's own response to its held inputs, x_d[k+1] = f(x_d[k], u_d[k]), so with dx = x - x_d and
du = u - u_d the linearisation about the reference has no affine term:

    dx[k+1] = A_k dx[k] + B_k du[k],  A_k = df/dx,  B_k = df/du at (x_d[k], u_d[k]),

with gamma = theta + T u2 / 2 and c(u2) = 2 psi(u2) (the chord per unit u1):
A_k = I + u1 c (-sin gamma, cos gamma, 0) e3', B_k = [c (cos gamma, sin gamma, 0),
u1 (c' cos gamma - c T/2 sin gamma, c' sin gamma + c T/2 cos gamma, 0) + (0, 0, T)].

Problem at sample k, over a horizon of N samples (`horizon`):

    min  sum_{i=1..N} dx_i' Q dx_i + sum_{i=0..N-1} du_i' R du_i
    s.t. the linear model from dx_0 = the measured pose minus x_d[k],
         |omega_r|, |omega_l| <= wheel_speed_max at every step, omega = wheel_speeds(u_d + du).

The states are eliminated (dX = Phi dx_0 + Gamma dU), leaving a QP in the 2N input deviations with
a positive definite Hessian H = Gamma' Qbar Gamma + Rbar. The linearisation depends on the
reference only, so it is made once, along the whole reference, when the run starts; and every A_k
is I + a_k e3' (the heading moves the position, nothing moves the heading), whose products add
their a's: Phi and Gamma are cumulative sums of the a_k (`condense`), not products. The QP's
unconstrained minimiser -H^-1 g (Cholesky) is taken when it respects the limits. Otherwise the QP
is solved in the wheel speeds, where the limits are bounds: min ||L' w - b||^2 subject to lb <= w
<= ub with H_w = L L', solved exactly by scipy's bounded-variable least squares (Stark and Parker's
BVLS, an active-set method; `scipy.optimize.lsq_linear(method="bvls")`). The first move u_d[k] +
du_0 is held; the problem is solved again at the next sample (receding horizon). At zero error dx_0
= 0 gives du = 0: the reference's own inputs, so on the exact model the MPC tracks at round-off, as
the paper's design does. Past the reference's end the horizon reads it at rest at its last pose.
The terminal weight is Q (no terminal set): stability comes from the horizon's length, not a proof.

Defaults, scaled to this robot by Bryson's rule (weights = inverse squared acceptable sizes):
position 5 cm (Q = 400 1/m^2 on x1 and x2), heading 0.1 rad (100 1/rad^2), speed deviation
0.1 m/s (R = 100 s^2/m^2) and turn-rate deviation 0.5 rad/s (4 s^2/rad^2): continuous-time
equivalents of about 2 rad/s on the along-track error (sqrt(400 / 100)) and 2.2 rad/s on the
lateral error at 0.5 m/s ((400 v^2 / 4)^(1/4)). Horizon 2 s (round(2 / T) samples, at least 2),
several times those time constants. wheel_speed_max = 15 rad/s: the motors' no-load speed at
12 V is 22.8 rad/s, and a third is left to the speed PID; dwmr's paths need at most 9.7 rad/s.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import cho_factor, cho_solve, solve_triangular
from scipy.optimize import lsq_linear

from dwmr.controllers._common import check_k, check_output, check_reference, nearest_branch, \
    read_pose
from dwmr.validation import check_positive
from dwmr.controllers.base import Action
from dwmr.model.kinematics import check_period, psi
from dwmr.model.references import Reference
from dwmr.model.geometry import NOMINAL

Q_POS = 400.0  # 1/m^2
Q_TH = 100.0  # 1/rad^2
R_V = 100.0  # s^2/m^2
R_W = 4.0  # s^2/rad^2
HORIZON_S = 2.0  # s
WHEEL_SPEED_MAX = 15.0  # rad/s


def matched_options(lam: float, T: float) -> dict:
    """Options at bandwidth lam [rad/s] (the sampling study's `matched` and `tuned` gains), by
    the continuous-time LQ problems the MPC's cost approximates (weights per sample, T -> 0):
    along-track e' = dv with q_pos e^2 + r_v dv^2 has the pole -sqrt(q_pos / r_v) = -lam;
    lateral e'' = v domega (states e, e_th) has the stable roots of r_w s^4 - q_th s^2 +
    q_pos v^2 = 0, -lam and -1.2 lam at the Kanayama baseline's nominal speed V_NOM = 0.2 m/s.
    With q_pos = 1: r_v = 1 / lam^2, r_w = V_NOM^2 / (1.44 lam^4), q_th = 2.44 lam^2 r_w. The
    horizon spans max(2 s, 3 / lam) (three of the slowest time constants), at most 100 samples."""
    from dwmr.controllers.kanayama import V_NOM

    r_w = V_NOM**2 / (1.44 * lam**4)
    horizon = min(100, max(2, round(max(HORIZON_S, 3 / lam) / T)))
    return {"q_pos": 1.0, "q_th": 2.44 * lam**2 * r_w, "r_v": 1 / lam**2, "r_w": r_w, "horizon": horizon}


def chord_factor(u2: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """c = 2 psi(u2) and its derivative c' = dc/du2, exact and smooth through u2 = 0."""
    u2 = np.asarray(u2, dtype=float)
    h = 0.5 * T * u2
    c = 2 * psi(u2, T)
    small = np.abs(h) < 1e-3
    safe = np.where(small, 1.0, u2)
    # c' = 2 (T/2 cos(h) u2 - sin(h)) / u2^2; its series -T^3 u2 / 12 + T^5 u2^3 / 480 near 0
    dc = np.where(small, -T**3 * u2 / 12 + T**5 * u2**3 / 480,
                  2 * (0.5 * T * np.cos(h) * safe - np.sin(h)) / safe**2)
    return c, dc


def linearise(poses: np.ndarray, inputs: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """A (N, 3, 3) and B (N, 3, 2) of eq. 6 at the poses (N, 3) and inputs (N, 2)."""
    u1, u2 = inputs[:, 0], inputs[:, 1]
    gamma = poses[:, 2] + 0.5 * T * u2
    c, dc = chord_factor(u2, T)
    cg, sg = np.cos(gamma), np.sin(gamma)
    n = len(poses)
    A = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    A[:, 0, 2] = -u1 * c * sg
    A[:, 1, 2] = u1 * c * cg
    B = np.zeros((n, 3, 2))
    B[:, 0, 0], B[:, 1, 0] = c * cg, c * sg
    B[:, 0, 1] = u1 * (dc * cg - 0.5 * T * c * sg)
    B[:, 1, 1] = u1 * (dc * sg + 0.5 * T * c * cg)
    B[:, 2, 1] = T
    return A, B


def condense(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Phi (3N, 3) and Gamma (3N, 2N) with dX = Phi dx_0 + Gamma dU, dX = (dx_1 .. dx_N), for A of
    `linearise`'s form, A_i = I + a_i e3' with a_i = (A_i[0, 2], A_i[1, 2], 0).

    Since e3' a = 0, (I + a e3')(I + b e3') = I + (a + b) e3': Phi_i = A_i .. A_0 = I + S_i e3' with
    S_i = a_0 + .. + a_i, and Gamma's block (i, j) = A_i .. A_(j+1) B_j = B_j + (S_i - S_j) (e3' B_j)
    for i >= j, zero above the diagonal. (The difference of two sums carries their round-off,
    eps |S|, as the products do: the same to round-off.)"""
    n = len(A)
    a = A[:, :, 2].copy()
    a[:, 2] = 0.0
    S = np.cumsum(a, axis=0)
    Phi = np.tile(np.eye(3), (n, 1))
    Phi[:, 2] += S.ravel()
    # laid out as Gamma is, (i, row, 2 j + column), every pass along a long axis and in place (a
    # temporary of Gamma's size costs more than the arithmetic)
    Gamma = np.subtract(S[:, :, None], np.repeat(S.T, 2, axis=1), out=np.empty((n, 3, 2 * n)))
    Gamma *= B[:, 2, :].ravel()
    Gamma += B.transpose(1, 0, 2).reshape(3, 2 * n)
    Gamma *= np.repeat(np.tri(n), 2, axis=1)[:, None, :]  # zero above the block diagonal
    return Phi, Gamma.reshape(3 * n, 2 * n)


class LinearMPC:
    """LTV MPC on the exact discrete model, linearised along the reference, with wheel-speed limits."""

    name = "mpc"
    columns = ("qp_active", "cost")
    units = {"qp_active": "bounds", "cost": ""}  # active wheel-speed bounds; the QP's cost, a pure number

    def __init__(self, T: float, horizon: int | None = None, q_pos: float = Q_POS, q_th: float = Q_TH,
                 r_v: float = R_V, r_w: float = R_W, wheel_speed_max: float = WHEEL_SPEED_MAX):
        self.T = check_period(T)
        if horizon is None:
            horizon = max(2, round(HORIZON_S / self.T))
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) and not (
                isinstance(horizon, float) and horizon.is_integer()):
            raise ValueError(f"horizon must be a whole number of samples >= 1, got {horizon!r}")
        if not 1 <= int(horizon) <= 400:
            raise ValueError(f"horizon must be a whole number of samples in [1, 400], got {horizon!r}")
        self.horizon = int(horizon)
        self.q = np.array([check_positive("q_pos", q_pos, "1/m^2")] * 2 + [check_positive("q_th", q_th, "1/rad^2")])
        self.r = np.array([check_positive("r_v", r_v, "s^2/m^2"), check_positive("r_w", r_w, "s^2/rad^2")])
        self.wheel_speed_max = check_positive("wheel_speed_max", wheel_speed_max, "rad/s")
        r, l = NOMINAL.wheel_radius, NOMINAL.half_axle
        self._W = np.array([[1 / r, l / r], [1 / r, -l / r]])  # (omega_r, omega_l) = W (u1, u2)
        self._W_inv = np.linalg.inv(self._W)

    def describe(self) -> dict:
        return {"controller": self.name, "design": "LTV MPC on the exact discrete model (eq. 6), linearised along "
                                                   "the reference; box QP in wheel speeds (BVLS)",
                "horizon": self.horizon, "horizon_s": self.horizon * self.T,
                "gains": {"q_pos": float(self.q[0]), "q_th": float(self.q[2]), "r_v": float(self.r[0]),
                          "r_w": float(self.r[1])},
                "wheel_speed_max_rad_s": self.wheel_speed_max}

    def reset(self, reference: Reference, pose: np.ndarray) -> None:
        check_reference(reference, self.T)
        n = self.horizon
        # the reference, then at rest at its last pose for the horizon's overhang
        self._poses = np.concatenate([reference.poses, np.repeat(reference.poses[-1:], n, axis=0)])
        self._inputs = np.concatenate([reference.inputs, np.zeros((n, 2))])
        self._last = reference.last
        self._qbar = np.tile(self.q, n)
        self._rbar = np.tile(self.r, n)
        # about each pose and the input held from it: every sample's window reads its rows
        self._A, self._B = linearise(self._poses[:len(self._inputs)], self._inputs, self.T)

    def plan(self, k: int, pose: np.ndarray) -> tuple[np.ndarray, int, float]:
        """(dU (N, 2), number of active wheel-speed bounds, predicted cost) at sample k from `pose`."""
        n = self.horizon
        ref_x, ref_u = self._poses[k:k + n], self._inputs[k:k + n]
        dx0 = np.asarray(pose, dtype=float) - ref_x[0]
        dx0[2] = nearest_branch(float(pose[2]), float(ref_x[0, 2])) - ref_x[0, 2]
        Phi, Gamma = condense(self._A[k:k + n], self._B[k:k + n])
        QG = self._qbar[:, None] * Gamma
        H = Gamma.T @ QG
        H[np.diag_indices_from(H)] += self._rbar
        free = Phi @ dx0  # the predicted states without moves
        g = QG.T @ free
        factor = cho_factor(H)
        dU = -cho_solve(factor, g)
        wheels = (ref_u + dU.reshape(n, 2)) @ self._W.T
        active = 0
        if np.abs(wheels).max() > self.wheel_speed_max:
            dU, active = self._bounded(H, g, ref_u)
        cost = float(dU @ H @ dU + 2 * g @ dU + free @ (self._qbar * free))
        return dU.reshape(n, 2), active, cost

    def _bounded(self, H: np.ndarray, g: np.ndarray, ref_u: np.ndarray) -> tuple[np.ndarray, int]:
        """The QP with the wheel-speed bounds, in wheel-speed deviations dw (du_i = W^-1 dw_i)."""
        n = self.horizon
        Tb = np.kron(np.eye(n), self._W_inv)
        Hw = Tb.T @ H @ Tb
        gw = Tb.T @ g
        L = np.linalg.cholesky(Hw)
        b = -solve_triangular(L, gw, lower=True)  # min dw' Hw dw + 2 gw' dw = ||L' dw - b||^2 - const
        ref_w = (ref_u @ self._W.T).ravel()
        lb, ub = -self.wheel_speed_max - ref_w, self.wheel_speed_max - ref_w
        res = lsq_linear(L.T, b, bounds=(lb, ub), method="bvls", tol=1e-13)
        dw = np.clip(res.x, lb, ub)  # bvls returns the bounds' values up to round-off
        active = int(np.sum((dw <= lb + 1e-9) | (dw >= ub - 1e-9)))
        return Tb @ dw, active

    def act(self, k: int, pose: np.ndarray) -> Action:
        check_k(k, self._last)
        read_pose(k, pose)
        dU, active, cost = self.plan(k, pose)
        u1, u2 = (float(v) for v in self._inputs[k] + dU[0])
        check_output(k, self.name, u1=u1, u2=u2)
        return Action(u1=u1, u2=u2, columns={"qp_active": active, "cost": cost})

