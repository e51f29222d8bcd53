"""Importing MuJoCo for omms: one install hint, an offscreen OpenGL backend, no log file.

Everything in omms that needs MuJoCo (the twin plant, ``omms animate --view twin``)
imports it through :func:`import_mujoco`, which

* turns a missing or broken ``mujoco`` into one :class:`~omms.config.ConfigError`
  line saying what to install (:data:`INSTALL`), in place of a traceback;
* picks an offscreen OpenGL backend by itself on a Linux machine without a
  screen (:func:`choose_gl`): MuJoCo reads ``MUJOCO_GL`` once, when it is
  imported, and its default (GLFW) needs a display;
* sends MuJoCo's warnings (e.g. "Nan, Inf or huge value in QACC") to the
  ``omms.twin`` logger (:func:`route_warnings`). MuJoCo's own default prints them
  on stdout and appends them to ``MUJOCO_LOG.TXT`` in the current folder.
"""
from __future__ import annotations

import ctypes.util
import logging
import os
import sys

from ..config import ConfigError, install_hint

__all__ = ["INSTALL", "GL_BACKENDS", "choose_gl", "import_mujoco", "require_mujoco",
           "route_warnings", "gl_hint"]

#: What to install for the twin (pyproject.toml's extra ``twin``).
INSTALL = install_hint("twin")

#: MUJOCO_GL values MuJoCo accepts on Linux (besides the 'disable' family).
GL_BACKENDS = ("egl", "osmesa", "glx", "glfw")

#: Offscreen backends tried when there is no screen, best first, with their libraries.
_OFFSCREEN = (("egl", "EGL"), ("osmesa", "OSMesa"))

log = logging.getLogger("omms.twin")


def _headless(environ) -> bool:
    """True on Linux without an X11 or Wayland display (GLFW cannot open a window)."""
    return (sys.platform.startswith("linux") and not environ.get("DISPLAY")
            and not environ.get("WAYLAND_DISPLAY"))


def choose_gl(environ=os.environ) -> str | None:
    """Set ``MUJOCO_GL`` for a machine without a screen, if the user has not set it.

    Only before MuJoCo is imported (it reads the variable then) and only on Linux
    without ``DISPLAY`` / ``WAYLAND_DISPLAY``: EGL if ``libEGL`` is found (it renders
    on the GPU, or on the CPU through Mesa), else OSMesa if ``libOSMesa`` is found.
    A ``PYOPENGL_PLATFORM`` already set to one of them wins, since MuJoCo's EGL and
    OSMesa modules refuse any other.

    Returns
    -------
    str or None
        The ``MUJOCO_GL`` in force afterwards (None: unset, MuJoCo's default).
    """
    current = environ.get("MUJOCO_GL")
    if current or "mujoco" in sys.modules or not _headless(environ):
        return current or None
    pinned = environ.get("PYOPENGL_PLATFORM", "").lower()
    for name, lib in _OFFSCREEN:
        if (not pinned or pinned == name) and ctypes.util.find_library(lib):
            environ["MUJOCO_GL"] = name
            return name
    return None


def gl_hint() -> str:
    """One sentence on what to set when offscreen rendering fails."""
    return ("without a screen set MUJOCO_GL=egl (needs libEGL, e.g. apt install libegl1) "
            "or MUJOCO_GL=osmesa (needs libOSMesa, e.g. apt install libosmesa6)")


def _forward(msg: str) -> None:
    log.warning("omms: MuJoCo warning: %s", msg.strip())


def route_warnings(mujoco) -> None:
    """Send MuJoCo's warnings to the ``omms.twin`` logger instead of stdout and
    ``MUJOCO_LOG.TXT`` (with no logging set up, Python prints them on stderr).

    A handler the user installed (``mujoco.set_mju_user_warning``) is left alone.
    MuJoCo's errors already reach Python as ``mujoco.FatalError`` and write no file.
    """
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_forward)


def require_mujoco(field: str, what: str = "the MuJoCo twin") -> None:
    """ConfigError now if mujoco is not installed, without importing it (0.5 s).

    For a check before work starts elsewhere (e.g. before a child process that
    would import it); :func:`import_mujoco` still reports a broken install.
    """
    import importlib.util
    try:
        missing = sys.modules.get("mujoco", False) is None or \
            importlib.util.find_spec("mujoco") is None
    except (ImportError, ValueError):
        missing = True
    if missing:
        raise ConfigError(field, f"{what} needs the mujoco package: {INSTALL}")


def import_mujoco(field: str, what: str = "the MuJoCo twin"):
    """The ``mujoco`` module, ready for omms, or a one-line ConfigError.

    Parameters
    ----------
    field : str
        The input that asked for MuJoCo, named in the error (e.g. ``"plant"``, ``"--view"``).
    what : str
        What needs it, for the message.

    Raises
    ------
    ConfigError
        ``field`` if mujoco is not installed or does not import; ``MUJOCO_GL`` if that
        variable holds a value MuJoCo rejects.
    """
    choose_gl()
    try:
        import mujoco
    except ModuleNotFoundError as exc:
        if (exc.name or "mujoco").split(".")[0] != "mujoco":
            raise ConfigError(field, f"{what} needs mujoco, which failed to import: "
                              f"{_first_line(exc)}") from None
        raise ConfigError(field, f"{what} needs the mujoco package: {INSTALL}") from None
    except ImportError as exc:
        raise ConfigError(field, f"{what} needs mujoco, which failed to import: "
                          f"{_first_line(exc)} ({INSTALL})") from None
    except RuntimeError as exc:
        # mujoco checks MUJOCO_GL when it is imported and raises RuntimeError for an
        # unknown value, even for a run that never renders.
        if "MUJOCO_GL" not in str(exc):
            raise
        raise ConfigError("MUJOCO_GL", f"{os.environ.get('MUJOCO_GL', '')!r} is not an OpenGL "
                          f"backend MuJoCo knows: use one of {', '.join(GL_BACKENDS)}, or unset "
                          "it (omms then picks egl or osmesa without a screen)") from None
    route_warnings(mujoco)
    return mujoco


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
