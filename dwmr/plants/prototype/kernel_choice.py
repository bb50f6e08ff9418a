"""Which inner-loop kernel a MuJoCo plant runs, without importing MuJoCo or numba.

"python" is `kernel.run_ticks`, the readable definition; "compiled" is `compiled.CompiledKernel`
(numba, the `fast` extra), the same ticks bit for bit. A plant runs `default_kernel()` unless
told: the environment's DWMR_KERNEL, else "python". Sweep workers, which run many runs each,
choose the compiled kernel when numba is installed (`prefer_compiled`): its cost is paid once
per process (docs/prototype.md: the measured cost and savings).
"""
from __future__ import annotations

import importlib.util
import os

KERNELS = ("python", "compiled")
ENV = "DWMR_KERNEL"


def default_kernel() -> str:
    """The environment's DWMR_KERNEL, else "python"; ValueError for an unknown name."""
    name = os.environ.get(ENV, "python")
    if name not in KERNELS:
        raise ValueError(f"{ENV} must be one of {', '.join(KERNELS)}, got {name!r}")
    return name


def compiled_available() -> bool:
    """Whether the compiled kernel can run here: numba (the `fast` extra) is installed."""
    return importlib.util.find_spec("numba") is not None


def prefer_compiled() -> None:
    """This process's plants run the compiled kernel when numba is installed, unless DWMR_KERNEL
    already says which (a worker process of a sweep)."""
    if ENV not in os.environ and compiled_available():
        os.environ[ENV] = "compiled"
