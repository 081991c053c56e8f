"""Files written atomically and byte for byte reproducibly.

Every file mobman writes (figures, tables, cached atlas sweeps, generated
kernel modules) goes through :func:`atomic_write`: the content is written
to a temporary file in the target folder and moved onto the target in one
``os.replace``, so a reader never sees half a file. A process killed while
writing leaves its temporary file behind; temporary files are named

    .<target name>.mobman-<pid>-<random>.tmp

and every later :func:`atomic_write` into the same folder removes those
whose process no longer runs (:func:`sweep_temporary`), so leftovers of a
killed run do not outlive the next run.

:func:`save_figure` writes a Matplotlib figure with fixed metadata (no
creation date, a fixed SVG hash salt), so two runs give identical bytes.
"""

import os
import re
import secrets
from pathlib import Path

__all__ = ["atomic_write", "write_bytes", "check_writable", "save_figure",
           "sweep_temporary", "TEMP_PATTERN", "FIXED_METADATA"]

#: Names of mobman's temporary files; group 1 is the writer's process id.
TEMP_PATTERN = re.compile(r"^\..+\.mobman-(\d+)-[0-9a-f]+\.tmp$")
#: Metadata per figure format: no creation date or other varying fields.
FIXED_METADATA = {"pdf": {"CreationDate": None, "ModDate": None},
                  "svg": {"Date": None},
                  "png": {},
                  "ps": {"CreationDate": None}, "eps": {"CreationDate": None}}
#: Any fixed date for formats that read ``SOURCE_DATE_EPOCH`` (PostScript).
SOURCE_DATE_EPOCH = "0"


def _alive(pid):
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:     # exists, owned by someone else
        return True
    return True


def sweep_temporary(folder):
    """Remove temporary files of dead mobman processes from `folder`.

    Returns the removed paths. Files of running processes (a concurrent
    writer) and files that cannot be removed are left alone.
    """
    removed = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    for name in names:
        match = TEMP_PATTERN.match(name)
        if match and not _alive(int(match.group(1))):
            path = Path(folder) / name
            try:
                path.unlink()
                removed.append(path)
            except OSError:
                pass
    return removed


def atomic_write(path, write):
    """Call ``write(tmp_path)`` and move the result onto `path` atomically.

    Parameters
    ----------
    path : str or Path
        The target file; its folder is created if needed.
    write : callable
        ``write(tmp)`` writes the whole content to the path `tmp` (a
        string) in the target's folder.

    Returns
    -------
    Path
        `path`. Raises the ``OSError`` of a folder that cannot be written;
        the temporary file is removed on any error.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    sweep_temporary(path.parent)
    tmp = path.parent / (f".{path.name}.mobman-{os.getpid()}-"
                         f"{secrets.token_hex(4)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)  # umask applies
    os.close(fd)
    try:
        write(str(tmp))
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def check_writable(folder):
    """Create `folder` if needed and check that a file can be written in it.

    Writes and removes a temporary file (named as :func:`atomic_write`
    names them) after sweeping the leftovers of dead processes; raises the
    ``OSError`` of a folder that cannot be created or written.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    sweep_temporary(folder)
    probe = folder / f".probe.mobman-{os.getpid()}-{secrets.token_hex(4)}.tmp"
    os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
    probe.unlink()
    return folder


def write_bytes(path, data):
    """Write `data` (bytes or str, UTF-8) to `path` atomically; returns `path`."""
    data = data.encode() if isinstance(data, str) else bytes(data)
    return atomic_write(path, lambda tmp: Path(tmp).write_bytes(data))


def save_figure(fig, path, format=None, dpi=150):
    """Write the Matplotlib figure `fig` to `path`, reproducibly and atomically.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or Path
        Target file; `format` defaults to its suffix.
    format : str, optional
        'png', 'pdf', 'svg', 'ps' or 'eps'.
    dpi : int
        Resolution of raster output.

    Returns
    -------
    Path
    """
    from matplotlib import rc_context

    path = Path(path)
    fmt = (format or path.suffix.lstrip(".")).lower()
    if fmt not in FIXED_METADATA:
        raise ValueError(f"format must be one of {', '.join(FIXED_METADATA)}, "
                         f"got {fmt!r}")
    if fmt in ("ps", "eps"):   # their date comes from the environment only
        os.environ.setdefault("SOURCE_DATE_EPOCH", SOURCE_DATE_EPOCH)
    with rc_context({"svg.hashsalt": "mobman"}):
        return atomic_write(path, lambda tmp: fig.savefig(
            tmp, format=fmt, dpi=dpi, metadata=FIXED_METADATA[fmt]))
