"""Whether pybullet's GUI can open a window here, found out without asking pybullet.

Part of `grasp_env.sim`, but it never imports pybullet: that is the point. On Linux pybullet's
GUI is an X11 window, and `pybullet.connect(pybullet.GUI)` without a reachable X server does
not fail, it hangs (in `btCreateInProcessExampleBrowser`, for as long as one waits). So before
a GUI connection is made, `require_display` checks that `DISPLAY` names an X server that accepts
a connection, within a couple of seconds, and raises `DisplayUnavailableError` saying what to
do otherwise. macOS and Windows open native windows and are not checked.
"""

from __future__ import annotations

import os
import re
import socket
import sys
from collections.abc import Mapping

__all__ = ["DisplayUnavailableError", "display_problem", "require_display"]

X11_TCP_BASE_PORT = 6000
_DISPLAY_RE = re.compile(r"^(?:(?P<protocol>[a-z]+)/)?(?P<host>[^:]*):(?P<number>\d+)(?:\.\d+)?$")


class DisplayUnavailableError(RuntimeError):
    """A GUI window was asked for on a machine without a usable display."""


def _connects(family: int, address, timeout: float) -> OSError | None:
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.settimeout(timeout)
    try:
        sock.connect(address)
    except OSError as err:
        return err
    finally:
        sock.close()
    return None


def display_problem(environ: Mapping[str, str] | None = None, timeout: float = 2.0) -> str | None:
    """Why pybullet's GUI could not open a window here, or None if a display looks usable.

    Args:
        environ: The environment variables to read (defaults to `os.environ`).
        timeout: Longest wait for the X server to accept a connection, seconds.

    Returns:
        A sentence fragment naming the problem (for an error message), or None.
    """
    if not sys.platform.startswith("linux"):
        return None  # native windows (macOS, Windows)
    environ = os.environ if environ is None else environ
    display = environ.get("DISPLAY", "").strip()
    if not display:
        if environ.get("WAYLAND_DISPLAY", "").strip():
            return (
                "only WAYLAND_DISPLAY is set and pybullet's GUI is an X11 window "
                "(DISPLAY, e.g. from XWayland, is not set)"
            )
        return "no display is set (the DISPLAY environment variable is empty)"
    match = _DISPLAY_RE.match(display)
    if match is None:
        return f"DISPLAY={display!r} is not an X display name like ':0' or 'host:10.0'"
    host, number = match.group("host"), int(match.group("number"))
    if host in ("", "unix") and match.group("protocol") in (None, "unix", "local"):
        path = f"/tmp/.X11-unix/X{number}"
        # Linux X servers listen on an abstract socket as well as (or instead of) the file.
        errors = [_connects(socket.AF_UNIX, address, timeout) for address in (path, "\0" + path)]
        if all(err is not None for err in errors):
            return f"no X server accepts connections at DISPLAY={display!r} ({path}: {errors[0]})"
        return None
    err = _connects(socket.AF_INET, (host, X11_TCP_BASE_PORT + number), timeout)
    if err is not None:
        port = X11_TCP_BASE_PORT + number
        return f"no X server accepts connections at DISPLAY={display!r} ({host}:{port}: {err})"
    return None


def require_display(
    what: str, instead: str = 'use render_mode="rgb_array" (no window; env.render() returns frames)'
) -> None:
    """Raise `DisplayUnavailableError` unless a GUI window can be opened here.

    Args:
        what: What needs the window, for the message (e.g. 'render_mode="human" opens ...').
        instead: The headless alternative to suggest first.

    Raises:
        DisplayUnavailableError: with a message that says what is missing and what to do.
    """
    problem = display_problem()
    if problem is None:
        return
    raise DisplayUnavailableError(
        f"{what}, which needs a display, but {problem}. Either {instead}, or run where a "
        "display is available, or start a virtual one, e.g. `xvfb-run -a python "
        "your_script.py` (package xvfb)."
    )
