"""mobman.io: atomic writes, swept temporary files, byte-identical figures."""

import os
import subprocess
import sys

import pytest
from matplotlib.figure import Figure

from mobman import io


def dead_pid():
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    return int(proc.stdout)


def test_atomic_write_replaces_the_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "sub" / "a.txt"
    io.write_bytes(target, "one")
    io.write_bytes(target, b"two")
    assert target.read_bytes() == b"two"
    assert sorted(p.name for p in target.parent.iterdir()) == ["a.txt"]


def test_a_failed_write_keeps_the_old_file_and_removes_its_temporary(tmp_path):
    target = tmp_path / "a.txt"
    io.write_bytes(target, "old")

    def broken(tmp):
        with open(tmp, "w") as f:
            f.write("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        io.atomic_write(target, broken)
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_temporaries_of_dead_processes_are_swept_by_the_next_write(tmp_path):
    dead = tmp_path / f".fig5.png.mobman-{dead_pid()}-0123abcd.tmp"
    alive = tmp_path / f".fig6.png.mobman-{os.getpid()}-0123abcd.tmp"
    other = tmp_path / ".fig5.png.ue0mlvx4.png"   # not ours: left alone
    for path in (dead, alive, other):
        path.write_bytes(b"partial")
    assert io.TEMP_PATTERN.match(dead.name) and not io.TEMP_PATTERN.match(other.name)
    io.write_bytes(tmp_path / "fig5.png", b"done")
    names = {p.name for p in tmp_path.iterdir()}
    assert names == {"fig5.png", alive.name, other.name}


def test_check_writable(tmp_path):
    assert io.check_writable(tmp_path / "new" / "folder").is_dir()
    assert list((tmp_path / "new" / "folder").iterdir()) == []
    (tmp_path / "file").write_text("x")
    with pytest.raises(OSError):
        io.check_writable(tmp_path / "file")
    with pytest.raises(OSError):
        io.check_writable("/proc/mobman-no-such-folder")


def figure():
    fig = Figure(figsize=(3, 2))
    ax = fig.add_subplot()
    ax.plot([0, 1, 2], [0, 1, 4], label="a line")
    ax.set_title("title")
    ax.legend()
    return fig


@pytest.mark.parametrize("fmt", ["png", "pdf", "svg"])
def test_save_figure_is_byte_identical(tmp_path, fmt, monkeypatch):
    monkeypatch.delenv("SOURCE_DATE_EPOCH", raising=False)
    a = io.save_figure(figure(), tmp_path / f"a.{fmt}")
    b = io.save_figure(figure(), tmp_path / f"b.{fmt}")
    assert a.read_bytes() == b.read_bytes() and a.stat().st_size > 100
    if fmt == "pdf":
        assert b"CreationDate" not in a.read_bytes()
    assert len(list(tmp_path.iterdir())) == 2


def test_save_figure_bad_format(tmp_path):
    with pytest.raises(ValueError, match="format must be one of"):
        io.save_figure(figure(), tmp_path / "a.gif")
    assert list(tmp_path.iterdir()) == []
