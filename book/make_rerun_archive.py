"""Make the source archive offered on the book's "Rerun this book" page.

Usage: python book/make_rerun_archive.py [--out book/_build/extra]

Writes ``mobman-rerun-VERSION.tar.gz``: one folder ``mobman-VERSION/`` holding
the repository's tracked files (the library, the notebooks with their stored
outputs and atlas tables, the lock, the Makefile, the book's sources, the tests),
a ``SOURCE_COMMIT`` file (the commit, and "dirty" if the tree had uncommitted
changes), and ``dist/mobman-VERSION.tar.gz``, the sdist of the library.  The tar
is deterministic: sorted names, fixed owner and modes, and every time stamp set
to the commit's time.  Also writes ``book/_build/rerun-archive.md``, the
fragment that the page includes (file name, size, SHA-256).
"""

from __future__ import annotations

import argparse
import gzip
import hashlib
import io
import os
import subprocess
import sys
import tarfile
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SKIP_DIRS = {".git", ".venv", "book/_build", ".pytest_cache", ".mobman-cache", "figures",
             "__pycache__", ".ipynb_checkpoints"}


def _git(*args):
    try:
        return subprocess.run(["git", *args], cwd=ROOT, check=True, capture_output=True,
                              text=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None


def source_files():
    """Tracked files (git), else every file outside build and cache folders."""
    listed = _git("ls-files", "-z", "--cached", "--others", "--exclude-standard")
    if listed is not None:
        names = [n for n in listed.split("\0") if n and (ROOT / n).is_file()]
    else:
        names = []
        for dirpath, dirnames, filenames in os.walk(ROOT):
            rel = Path(dirpath).relative_to(ROOT)
            dirnames[:] = [d for d in dirnames if str(rel / d).lstrip("./") not in SKIP_DIRS
                           and d not in SKIP_DIRS and not d.endswith(".egg-info")]
            names += [str(rel / f) for f in filenames if not f.endswith((".nbi", ".nbc"))]
        names = [n[2:] if n.startswith("./") else n for n in names]
    return sorted(n for n in names if n != "SOURCE_COMMIT")


def build_sdist(folder):
    """The library's sdist (setuptools, no network), written into `folder`."""
    code = ("import sys; from setuptools import build_meta as b; "
            "print(b.build_sdist(sys.argv[1]))")
    name = subprocess.run([sys.executable, "-c", code, str(folder)], cwd=ROOT, check=True,
                          capture_output=True, text=True).stdout.strip().splitlines()[-1]
    return Path(folder) / name


def make_archive(out):
    """Write the archive and the page fragment; return the archive's path."""
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    commit = (_git("rev-parse", "HEAD") or "").strip()
    dirty = bool((_git("status", "--porcelain", "--untracked-files=no") or "").strip())
    if not commit and (ROOT / "SOURCE_COMMIT").is_file():  # an archive, rebuilt
        stamp = (ROOT / "SOURCE_COMMIT").read_text()
    else:
        stamp = f"{commit or 'unknown'}{' dirty' if dirty else ''}\n"
    mtime = int((_git("log", "-1", "--format=%ct") or "0").strip() or 0)
    top = f"mobman-{version}"
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"mobman-rerun-{version}.tar.gz"

    def add(tar, name, data):
        info = tarfile.TarInfo(f"{top}/{name}")
        info.size, info.mtime, info.mode = len(data), mtime, 0o644
        if name in ("Makefile",) or name.endswith(".sh") or name.startswith(".ci/"):
            info.mode = 0o755
        info.uid = info.gid = 0
        info.uname = info.gname = ""
        tar.addfile(info, io.BytesIO(data))

    with tempfile.TemporaryDirectory() as tmp:
        sdist = build_sdist(tmp)
        files = [(n, (ROOT / n).read_bytes()) for n in source_files()]
        files += [("SOURCE_COMMIT", stamp.encode()),
                  (f"dist/{sdist.name}", sdist.read_bytes())]
        buf = io.BytesIO()
        with tarfile.open(fileobj=buf, mode="w", format=tarfile.PAX_FORMAT) as tar:
            for name, data in sorted(files):
                add(tar, name, data)
        fd, tmpname = tempfile.mkstemp(dir=out, prefix=".rerun.", suffix=".tmp")
        with os.fdopen(fd, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb",
                                                      mtime=mtime, filename="") as gz:
            gz.write(buf.getvalue())
        os.replace(tmpname, path)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    fragment = ROOT / "book" / "_build" / "rerun-archive.md"
    fragment.parent.mkdir(parents=True, exist_ok=True)
    rel = os.path.relpath(path, ROOT / "book")
    fragment.write_text(
        f"{{download}}`{path.name} <{rel}>` "
        f"({path.stat().st_size / 1e6:.1f} MB, {len(files)} files; made from commit "
        f"`{stamp.split()[0]}`{' with uncommitted changes' if 'dirty' in stamp else ''})."
        f" SHA-256: `{digest}`.\n", encoding="utf-8")
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "book" / "_build" / "extra")
    args = ap.parse_args(argv)
    path = make_archive(args.out)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
