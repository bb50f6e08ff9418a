"""dwmr: a MuJoCo testbed for discrete-time path tracking of a differential-drive mobile robot."""
