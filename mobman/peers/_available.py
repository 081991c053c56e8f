"""Which optional peers can be imported, and the one line that says why not."""

import importlib

__all__ = ["INSTALL", "require", "missing"]

#: How to install the optional peers (casadi, ompl).
INSTALL = "pip install mobman[peers]"


def require(package):
    """Import and return `package`, or raise ImportError with the fix."""
    try:
        return importlib.import_module(package)
    except ImportError as exc:
        raise ImportError(f"{package} is not installed ({exc}); "
                          f"install it with: {INSTALL}") from None


def missing(package):
    """None if `package` imports, else the one-line message of :func:`require`."""
    try:
        require(package)
    except ImportError as exc:
        return str(exc)
    return None
