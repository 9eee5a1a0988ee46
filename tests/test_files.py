import errno
import math
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from sevnav import files
from sevnav.files import (
    FolderInUseError,
    atomic_path,
    json_safe,
    lock_folder,
    new_output,
    open_atomic,
    write_atomic,
)

REPO = Path(__file__).resolve().parents[1]  # subprocesses import this checkout's sevnav


def _names(folder):
    return sorted(p.name for p in folder.iterdir())


def test_write_atomic_writes_utf8_bytes_and_str(tmp_path):
    write_atomic(tmp_path / "a.txt", "J = ∫ (0.1 + c) ds – ok")
    write_atomic(tmp_path / "b.bin", b"\x00\xff")
    assert (tmp_path / "a.txt").read_bytes() == "J = ∫ (0.1 + c) ds – ok".encode()
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\xff"
    assert _names(tmp_path) == ["a.txt", "b.bin"]


def test_missing_folders_are_created_and_a_file_in_the_way_is_named(tmp_path):
    write_atomic(tmp_path / "x" / "y" / "z.json", "{}")
    assert (tmp_path / "x" / "y" / "z.json").read_text(encoding="utf-8") == "{}"
    blocker = tmp_path / "frame.png"
    blocker.write_bytes(b"png")
    with pytest.raises(NotADirectoryError) as info:
        write_atomic(blocker / "metrics.json", "{}")
    assert info.value.filename == str(blocker) and "not a folder" in str(info.value)


class _FullDisk:
    """A binary file whose writes fail as on a full disk, after writing a few bytes."""

    def __init__(self, path, mode, **kwargs):
        self._f = open(path, mode, **kwargs)  # noqa: SIM115

    def write(self, data):
        self._f.write(data[:3])
        raise OSError(errno.ENOSPC, "No space left on device")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._f.close()


@pytest.mark.parametrize("mode", ["w", "wb"])
def test_a_full_disk_leaves_the_old_file_and_no_temporary_file(tmp_path, monkeypatch, mode):
    target = tmp_path / "summary.json"
    target.write_text("old", encoding="utf-8")
    monkeypatch.setattr(files, "open", _FullDisk, raising=False)
    with pytest.raises(OSError) as info:
        with open_atomic(target, mode) as f:
            f.write("new" if mode == "w" else b"new")
    assert info.value.errno == errno.ENOSPC and info.value.filename == str(target)
    assert target.read_text(encoding="utf-8") == "old"
    assert _names(tmp_path) == ["summary.json"]


def test_a_full_disk_on_a_new_file_leaves_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(files, "open", _FullDisk, raising=False)
    with pytest.raises(OSError):
        write_atomic(tmp_path / "plan.png", b"\x89PNG" * 100)
    assert _names(tmp_path) == []


def test_an_exception_inside_atomic_path_keeps_the_target(tmp_path):
    target = tmp_path / "plot.png"
    target.write_bytes(b"old")
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise KeyboardInterrupt
    assert target.read_bytes() == b"old" and _names(tmp_path) == ["plot.png"]


def test_temporary_names_are_unique_in_the_targets_folder_and_keep_its_suffix(tmp_path):
    target = tmp_path / "plan.png"
    with atomic_path(target) as a, atomic_path(target) as b:
        assert a != b and a.parent == b.parent == tmp_path
        assert a.suffix == b.suffix == ".png" and a.name.startswith(".plan.png.")
        a.write_bytes(b"first")
        b.write_bytes(b"second")
    assert target.read_bytes() in (b"first", b"second")
    assert _names(tmp_path) == ["plan.png"]


def test_outputs_get_the_usual_permissions(tmp_path):
    umask = os.umask(0o022)
    try:
        write_atomic(tmp_path / "a.txt", "x")
    finally:
        os.umask(umask)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o644


@pytest.mark.skipif(sys.platform == "win32", reason="fcntl locks")
def test_a_locked_folder_refuses_a_second_holder_and_names_the_first(tmp_path):
    with lock_folder(tmp_path / "out", what="sevnav benchmark run"):
        code = textwrap.dedent(
            f"""
            from sevnav.files import lock_folder
            with lock_folder({str(tmp_path / "out")!r}, what="sevnav benchmark run"):
                pass
            """
        )
        proc = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO
        )
        assert proc.returncode != 0 and "FolderInUseError" in proc.stderr
        assert f"in use by another sevnav benchmark run (process {os.getpid()})" in proc.stderr
        with pytest.raises(FolderInUseError) as info:  # also within one process
            with lock_folder(tmp_path / "out"):
                pass
        assert info.value.errno == errno.EBUSY and info.value.filename == str(tmp_path / "out")
    with lock_folder(tmp_path / "out"):  # released
        pass


@pytest.mark.skipif(sys.platform == "win32", reason="fcntl locks")
def test_the_lock_of_a_killed_holder_is_released(tmp_path):
    code = textwrap.dedent(
        f"""
        import sys, time
        from sevnav.files import lock_folder
        with lock_folder({str(tmp_path)!r}):
            print("locked", flush=True)
            time.sleep(60)
        """
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, cwd=REPO
    )
    try:
        assert proc.stdout.readline().strip() == "locked"
        with pytest.raises(FolderInUseError):
            with lock_folder(tmp_path):
                pass
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
    assert (tmp_path / files.LOCK_NAME).is_file()  # the stale file stays, unlocked
    with lock_folder(tmp_path):
        pass


def test_json_safe_turns_non_finite_into_null_recursively():
    value = {"a": math.inf, "b": [1.0, math.nan, (2, -math.inf)], "c": "x", "d": {"e": math.nan}}
    assert json_safe(value) == {"a": None, "b": [1.0, None, [2, None]], "c": "x", "d": {"e": None}}


# -- links, new outputs and the temporary siblings of killed runs -------------------------------


def test_a_released_lock_leaves_no_file_behind(tmp_path):
    with lock_folder(tmp_path, what="sevnav benchmark run"):
        pid, what = (tmp_path / files.LOCK_NAME).read_text(encoding="utf-8").splitlines()
        assert (int(pid), what) == (os.getpid(), "sevnav benchmark run")
    assert list(tmp_path.iterdir()) == []
    with lock_folder(tmp_path):  # and it is taken again as before
        assert (tmp_path / files.LOCK_NAME).is_file()
    assert list(tmp_path.iterdir()) == []


def test_a_lock_file_removed_before_it_was_locked_is_not_trusted(tmp_path, monkeypatch):
    """Its owner removed the file between this process's open and flock: take the new one."""
    import fcntl

    lock, real_flock, calls = tmp_path / files.LOCK_NAME, fcntl.flock, []

    def flock_after_the_owner_left(fd, operation):
        calls.append(os.fstat(fd).st_ino)
        if len(calls) == 1:
            os.unlink(lock)  # the previous owner's release, just before this flock
        return real_flock(fd, operation)

    monkeypatch.setattr(fcntl, "flock", flock_after_the_owner_left)
    with lock_folder(tmp_path):
        assert len(calls) == 2  # the first (removed) file was given up
        assert lock.stat().st_ino == calls[1]  # the held file is the one at the path
        assert int(lock.read_text(encoding="utf-8").split()[0]) == os.getpid()


def test_the_lock_never_writes_through_a_planted_link(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n", encoding="utf-8")
    out = tmp_path / "out"
    out.mkdir()
    (out / files.LOCK_NAME).symlink_to(victim)
    with pytest.raises(OSError, match="symbolic link") as info, lock_folder(out):
        pass
    assert info.value.filename == str(out / files.LOCK_NAME)
    assert victim.read_text(encoding="utf-8") == "precious\n"


def test_an_atomic_write_replaces_a_planted_link_not_its_target(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n", encoding="utf-8")
    link = tmp_path / "out" / "a.json"
    link.parent.mkdir()
    link.symlink_to(victim)
    write_atomic(link, "{}")
    assert not link.is_symlink() and link.read_text(encoding="utf-8") == "{}"
    assert victim.read_text(encoding="utf-8") == "precious\n"


@pytest.mark.parametrize("kind", ["folder", "file"])
def test_a_new_output_appears_only_when_complete(tmp_path, kind):
    target = tmp_path / ("bag" if kind == "folder" else "out.bag")
    with new_output(target) as work:
        assert work.name == target.name and work.parent.parent == tmp_path
        assert not target.exists()
        if kind == "folder":
            work.mkdir()
            (work / "bag.mcap").write_bytes(b"data")
        else:
            work.write_bytes(b"data")
    assert _names(tmp_path) == [target.name]
    inner = target / "bag.mcap" if kind == "folder" else target
    assert inner.read_bytes() == b"data"


def test_a_failed_new_output_leaves_nothing(tmp_path):
    with pytest.raises(RuntimeError, match="boom"), new_output(tmp_path / "bag") as work:
        work.mkdir()
        raise RuntimeError("boom")
    assert _names(tmp_path) == []


@pytest.mark.parametrize("kind", ["folder", "file"])
def test_a_new_output_never_replaces_what_another_run_finished_first(tmp_path, kind):
    target = tmp_path / ("bag" if kind == "folder" else "out.bag")
    with pytest.raises(FileExistsError, match="another run") as info, new_output(target) as work:
        if kind == "folder":
            work.mkdir()
            (work / "mine").write_bytes(b"loser")
            target.mkdir()
            (target / "theirs").write_bytes(b"winner")
        else:
            work.write_bytes(b"loser")
            target.write_bytes(b"winner")
    assert info.value.filename == str(target)
    assert _names(tmp_path) == [target.name]
    kept = target / "theirs" if kind == "folder" else target
    assert kept.read_bytes() == b"winner"
    with pytest.raises(FileExistsError, match="exists already"), new_output(target):
        pass


def _dead_pid():
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_partial_siblings_of_dead_runs_are_removed_those_of_live_ones_kept(tmp_path):
    target = tmp_path / "panels.mp4"
    assert files.partial_path(target).name == f".panels.{os.getpid()}.partial.mp4"
    dead = tmp_path / f".panels.{_dead_pid()}.partial.mp4"
    dead.write_bytes(b"cut")
    live = tmp_path / f".panels.{os.getppid()}.partial.mp4"
    live.write_bytes(b"being written")
    other = tmp_path / f".panels.{_dead_pid()}.partial.avi"  # another target's
    other.write_bytes(b"x")
    assert files.remove_stale_partials(target) == [dead]
    assert _names(tmp_path) == sorted([live.name, other.name])


def test_a_new_output_killed_midway_is_cleaned_up_by_the_next_run(tmp_path):
    target = tmp_path / "bag"
    code = textwrap.dedent(
        f"""
        import os, signal
        from sevnav.files import new_output
        with new_output({str(target)!r}) as work:
            work.mkdir()
            (work / "half.mcap").write_bytes(b"half")
            os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, check=False)
    assert proc.returncode == -signal.SIGKILL
    assert _names(tmp_path) == [".bag.partial"]
    with new_output(target) as work:  # takes the killed run's folder over
        assert sorted(p.name for p in work.parent.iterdir()) == [files.OWNER_NAME]
        work.mkdir()
    assert _names(tmp_path) == ["bag"]


def test_a_second_writer_of_one_output_fails_at_once_naming_the_first(tmp_path):
    target = tmp_path / "out.bag"
    code = textwrap.dedent(
        f"""
        import time
        from sevnav.files import new_output
        with new_output({str(target)!r}) as work:
            work.write_bytes(b"first")
            print("writing", flush=True)
            time.sleep(60)
        """
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, cwd=REPO
    )
    try:
        assert proc.stdout.readline().strip() == "writing"
        with pytest.raises(FileExistsError, match=f"another run \\(process {proc.pid}\\)"):
            with new_output(target):
                pass
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
    assert _names(tmp_path) == [".out.bag.partial"]


def test_a_lock_names_what_holds_it_not_what_asks(tmp_path):
    with lock_folder(tmp_path, what="sevnav benchmark run"):
        with pytest.raises(FolderInUseError, match=r"another sevnav benchmark run \(process"):
            with lock_folder(tmp_path, what="plan-from-image run"):
                pass
