"""Whether a native window can open here: the native Rerun viewer (`--spawn`) needs one, the
web viewer and offscreen rendering do not."""
from __future__ import annotations

import os
import sys


def has_display(environ: dict | None = None) -> bool:
    """True when a native window can open: DISPLAY or WAYLAND_DISPLAY set (X11 / Wayland), or not
    Linux (macOS and Windows always have a window system)."""
    env = os.environ if environ is None else environ
    if not sys.platform.startswith("linux"):
        return True
    return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))
