"""Provenance: which code, environment and machine produced a set of results.

`build_record` gathers what a reader needs to judge a number's origin: the git
commit (and whether the work tree had uncommitted changes), the date, Python and
the versions of the scientific packages, the BLAS library and the kernel it
picked for this CPU (via threadpoolctl), the CPU model, and the SHA-256 of
``environment/requirements.lock``.  `write_provenance` stores it as
``provenance.json``; ``python -m mobman reproduce`` writes one beside
``results.csv`` and the book's "How this book was built" page shows one.

The BLAS kernel matters: the same lock gives last-digit differences under
another OpenBLAS kernel or thread count, which is why the notebooks print only
the digits that survive them (see the README's portability notes).

>>> record = build_record()
>>> {'commit', 'dirty', 'blas', 'cpu', 'lock_sha256'} <= set(record)
True
>>> record["packages"]["numpy"] == __import__("numpy").__version__
True
"""

from __future__ import annotations

import argparse
import datetime as _dt
import hashlib
import json
import os
import platform
import subprocess
import sys
import tempfile
from importlib import metadata
from pathlib import Path

__all__ = ["PACKAGES", "build_record", "write_provenance", "to_markdown"]

#: Distributions whose versions are recorded (missing ones are recorded as None).
PACKAGES = ("numpy", "scipy", "numba", "llvmlite", "matplotlib", "pandas",
            "jupyter-book", "myst-nb", "sphinx", "nbval", "threadpoolctl")
#: Environment variables that change what the BLAS computes or how fast.
BLAS_ENV = ("OPENBLAS_CORETYPE", "OPENBLAS_NUM_THREADS", "OPENBLAS_L2_SIZE",
            "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")

_ROOT = Path(__file__).resolve().parent.parent
_LOCK = _ROOT / "environment" / "requirements.lock"


def _git(*args, cwd=_ROOT):
    try:
        out = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True,
                             timeout=20, check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip()


def _commit(root=_ROOT):
    """(commit, dirty, source) from git, else from a SOURCE_COMMIT file of an archive."""
    commit = _git("rev-parse", "HEAD", cwd=root)
    if commit:
        status = _git("status", "--porcelain", "--untracked-files=no", cwd=root)
        return commit, (None if status is None else bool(status)), "git"
    stamp = Path(root) / "SOURCE_COMMIT"
    if stamp.is_file():
        words = stamp.read_text(encoding="utf-8").split()
        if words:
            return words[0], "dirty" in words[1:], "SOURCE_COMMIT file"
    return None, None, "unknown (neither a git checkout nor a source archive)"


def _version(dist):
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def _cpu_model():
    try:
        text = Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace")
    except OSError:
        text = ""
    for key in ("model name", "Model", "Hardware", "cpu model"):
        for line in text.splitlines():
            name, _, value = line.partition(":")
            if name.strip() == key and value.strip():
                return value.strip()
    return platform.processor() or platform.machine() or None


def _blas():
    """One entry per BLAS/OpenMP library loaded by numpy and scipy (threadpoolctl)."""
    import numpy  # noqa: F401 - loads numpy's BLAS
    import scipy.linalg  # noqa: F401 - loads scipy's BLAS
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return [{"error": "threadpoolctl is not installed"}]
    keep = ("user_api", "internal_api", "version", "architecture", "num_threads",
            "threading_layer", "prefix")
    libs = []
    for info in threadpool_info():
        entry = {k: info[k] for k in keep if k in info}
        entry["library"] = Path(info.get("filepath", "")).name
        libs.append(entry)
    return sorted(libs, key=lambda e: (e.get("user_api", ""), e["library"]))


def _sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 16), b""):
            h.update(chunk)
    return h.hexdigest()


def build_record(lock=None):
    """The provenance of results computed in this process, as a JSON-able dict.

    Parameters
    ----------
    lock : path-like, optional
        The lock file to hash; default ``environment/requirements.lock`` of
        this source tree.  An explicit path that does not exist is an error;
        the default one missing (an installed wheel) is recorded as None.

    Returns
    -------
    dict
        Keys ``commit``, ``dirty``, ``commit_source``, ``date`` (UTC, ISO 8601;
        ``SOURCE_DATE_EPOCH`` if set), ``mobman``, ``python``, ``platform``,
        ``packages``, ``blas`` (list of threadpoolctl entries, with the
        ``architecture`` = kernel OpenBLAS picked), ``blas_env``, ``cpu``,
        ``cpu_count``, ``lock`` (path) and ``lock_sha256``.

    Raises
    ------
    FileNotFoundError
        If `lock` is given and is not a file.
    """
    if lock is not None:
        lock = Path(lock)
        if not lock.is_file():
            raise FileNotFoundError(f"build_record: lock file {lock} does not exist")
    elif _LOCK.is_file():
        lock = _LOCK
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    when = (_dt.datetime.fromtimestamp(int(epoch), _dt.timezone.utc) if epoch
            else _dt.datetime.now(_dt.timezone.utc))
    commit, dirty, source = _commit()
    from . import __version__
    return {
        "commit": commit,
        "dirty": dirty,
        "commit_source": source,
        "date": when.replace(microsecond=0).isoformat(),
        "mobman": __version__,
        "python": platform.python_version(),
        "python_implementation": platform.python_implementation(),
        "platform": f"{platform.system()} {platform.release()} {platform.machine()}",
        "packages": {name: _version(name) for name in PACKAGES},
        "blas": _blas(),
        "blas_env": {k: os.environ[k] for k in BLAS_ENV if k in os.environ},
        "cpu": _cpu_model(),
        "cpu_count": os.cpu_count(),
        "lock": None if lock is None else str(lock),
        "lock_sha256": None if lock is None else _sha256(lock),
    }


def _atomic_text(path, text):
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def write_provenance(folder, record=None):
    """Write ``provenance.json`` (`build_record` unless `record` is given) into `folder`.

    The folder is created if missing; the file is replaced atomically.
    Returns the path written.  Raises NotADirectoryError if `folder` is a file.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise NotADirectoryError(f"write_provenance: {folder} is not a folder")
    folder.mkdir(parents=True, exist_ok=True)
    record = build_record() if record is None else record
    return _atomic_text(folder / "provenance.json",
                        json.dumps(record, indent=2, sort_keys=True) + "\n")


def to_markdown(record):
    """The record as a Markdown table (for the book's "How this book was built")."""
    commit = f"`{record['commit']}`" if record["commit"] else "unknown"
    if record["dirty"]:
        commit += ", with uncommitted changes"
    rows = [("commit", f"{commit} ({record['commit_source']})"),
            ("built", record["date"]),
            ("mobman", record["mobman"]),
            ("Python", f"{record['python']} ({record['python_implementation']}), "
                       f"{record['platform']}"),
            ("CPU", f"{record['cpu']}, {record['cpu_count']} logical cores")]
    rows += [(name, v or "not installed") for name, v in record["packages"].items()]
    for lib in record["blas"]:
        if "error" in lib:
            rows.append(("BLAS", lib["error"]))
            continue
        rows.append((f"{lib.get('user_api', '?')} library",
                     f"{lib.get('internal_api', '?')} {lib.get('version', '')} "
                     f"`{lib['library']}`, kernel {lib.get('architecture') or 'n/a'}, "
                     f"{lib.get('num_threads', '?')} threads"))
    env = ", ".join(f"{k}={v}" for k, v in record["blas_env"].items()) or "none set"
    rows.append(("BLAS environment", env))
    rows.append(("lock SHA-256", f"`{record['lock_sha256'] or 'no lock file'}`"))
    lines = ["| what | this build |", "|---|---|"] + [f"| {k} | {v} |" for k, v in rows]
    return "\n".join(lines) + "\n"


def main(argv=None):
    """``python -m mobman.provenance [--json FILE] [--markdown FILE]``; prints JSON."""
    ap = argparse.ArgumentParser(prog="python -m mobman.provenance",
                                 description="Record how results are being produced.")
    ap.add_argument("--json", type=Path, help="write the record to this JSON file")
    ap.add_argument("--markdown", type=Path, help="write a Markdown table to this file")
    ap.add_argument("--lock", type=Path, help="lock file to hash")
    args = ap.parse_args(argv)
    record = build_record(args.lock)
    text = json.dumps(record, indent=2, sort_keys=True) + "\n"
    for path, content in ((args.json, text), (args.markdown, None)):
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            _atomic_text(path, text if content else to_markdown(record))
    if args.json is None and args.markdown is None:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
