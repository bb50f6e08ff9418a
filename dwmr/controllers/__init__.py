"""Every controller, plug-ins of the same loop: the interface (`base`), the paper's commuted
exact design (`paper`, laws w and w~), its robust variants (`robust`: exact_robust; `point`:
exact_point), and the baselines the studies compare them with:

- `euler`: a discrete-time linearizing law designed on the forward-Euler model (refs. Corradini
  et al., Wargui et al. of the paper);
- `dfl`: the continuous-time dynamic feedback linearization of Oriolo, De Luca, Vendittelli
  (2002), emulated (sampled, held, integrator advanced by T);
- `kanayama`: the continuous-time law of Kanayama et al. (1990), emulated.

All are tuned to the same bandwidth: the paper's dominant e2 poles (0.95, 0.94) at T = 0.5 s
mapped to continuous time, -0.1026 and -0.1238 rad/s (see `_common`).

The trackers people use (`TRACKERS`), each from its published law, with gains scaled to
this robot (each module says how):
- `pure_pursuit`: Coulter's pure pursuit, look-ahead k v + L_fc;
- `rear_wheel`: Samson's rear-wheel (axle-centre) feedback;
- `lqr`: discrete LQR steering on the linearised path error at period T (exact Riccati solution);
- `mpc`: linear time-varying MPC on the exact discrete model, with wheel-speed limits.
The first three are path followers with one speed law and one local projection (`_follower`,
`_path`). Each is registered by name in `dwmr.runs.registry.CONTROLLERS`; its gains are its options.
"""
TRACKERS = ("pure_pursuit", "rear_wheel", "lqr", "mpc")
