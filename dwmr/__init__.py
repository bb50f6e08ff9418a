"""dwmr: a MuJoCo testbed for discrete-time path tracking of a differential-drive mobile robot."""
import os

# dwmr's linear algebra is on tiny matrices (the LQR's Riccati equation, the MPC's QP) and its
# parallelism is one process per run. OpenBLAS's worker threads gain nothing on such sizes and,
# on a loaded machine, make scipy's Riccati solver 30 times slower (measured: 50 ms against
# 1.6 ms per solve). This takes effect when dwmr is imported before numpy (the command line, the
# sweep's workers); a user's own setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

# MuJoCo picks its OpenGL backend when it is first imported. On Linux dwmr renders (`--video`, the
# Gymnasium environment's rgb_array) offscreen with EGL, which needs neither a display nor a GPU
# (Mesa's software renderer); glfw, MuJoCo's default, needs a display. A user's own setting wins.
if __import__("sys").platform.startswith("linux"):
    os.environ.setdefault("MUJOCO_GL", "egl")
