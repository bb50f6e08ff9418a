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

# Rerun's own log lines when a live stream breaks (its gRPC client's and the recording stream's
# errors) say what dwmr then says in one line, with the cause: the stream broke, the run directory
# is complete. They are left out by default; every other Rerun warning stays. A user's own
# setting wins.
os.environ.setdefault("RUST_LOG", "warn,re_grpc_client=off,re_sdk::recording_stream=off")

# The names a user's own parts and scripts need, importable from dwmr itself (`from dwmr import
# Controller, RunSpec`); each module is imported on first use, so `import dwmr` stays light (no
# MuJoCo, Rerun or matplotlib).
_FACE = {
    "Action": "dwmr.controllers.base", "ControlFailure": "dwmr.controllers.base", "Controller": "dwmr.controllers.base",
    "Hold": "dwmr.plants.base", "Plant": "dwmr.plants.base", "PlantFailure": "dwmr.plants.base",
    "Reference": "dwmr.model.references",
    "CONTROLLERS": "dwmr.runs.registry", "PATHS": "dwmr.runs.registry", "PLANTS": "dwmr.runs.registry",
    "RunSpec": "dwmr.runs.spec", "execute": "dwmr.runs.spec", "simulate": "dwmr.runs.spec",
}
__all__ = list(_FACE)


def __getattr__(name: str):
    if name not in _FACE:
        raise AttributeError(f"module 'dwmr' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(_FACE[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_FACE})
