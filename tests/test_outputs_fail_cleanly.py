"""Outputs are written whole or not at all, and a folder that cannot take them is one message
naming the path, exit 2: a read-only folder, a full disk, a file where a folder should be."""

from __future__ import annotations

import shutil
import subprocess

import pytest

from runtime.atomic import OutputError, write_text_atomic

from conftest import TASKS, iterplan_exe


def _can_mount() -> bool:
    if shutil.which("unshare") is None:
        return False
    probe = subprocess.run(["unshare", "-rm", "sh", "-c", "mount -t tmpfs -o size=16k tmpfs /mnt"],
                           capture_output=True)
    return probe.returncode == 0


needs_mount = pytest.mark.skipif(not _can_mount(), reason="needs unshare and tmpfs mounts (a user namespace)")


def in_small_fs(folder, options: str, *args):
    """Run `iterplan ARGS` with a fresh tmpfs (mount ``options``) mounted on ``folder``."""
    cmd = " ".join(f"'{a}'" for a in [iterplan_exe(), *map(str, args)])
    script = f"mount -t tmpfs -o {options} tmpfs '{folder}' && {cmd}"
    proc = subprocess.run(["unshare", "-rm", "sh", "-c", script], capture_output=True, text=True,
                          cwd=folder.parent)
    return proc.returncode, proc.stdout, proc.stderr


@needs_mount
def test_compile_into_a_full_disk(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    code, _out, err = in_small_fs(out, "size=4k", "compile", TASKS / "search_and_map.yaml", "-o", out)
    assert code == 2, err
    assert "Traceback" not in err and "the disk is full" in err and str(out) in err


@needs_mount
def test_compile_into_a_read_only_folder(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    code, _out, err = in_small_fs(out, "ro", "compile", TASKS / "fire_patrol.yaml", "-o", out)
    assert code == 2, err
    assert "Traceback" not in err and "read-only" in err and str(out / "fire_patrol.lts") in err


@needs_mount
def test_sim_into_a_full_disk(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    code, _out, err = in_small_fs(out, "size=8k", "sim", TASKS / "fire_patrol.yaml", "-o", out, "--quiet")
    assert code == 2, err
    assert "Traceback" not in err and "the disk is full" in err and str(out) in err


def test_compile_where_a_file_is_in_the_way(tmp_path, run_cli):
    (tmp_path / "out").write_text("a file, not a folder")
    code, _out, err = run_cli("compile", TASKS / "fire_patrol.yaml", "-o", tmp_path / "out" / "sub")
    assert code == 2, err
    assert "Traceback" not in err and "a file is where a folder should be" in err


def test_sim_where_a_file_is_in_the_way(tmp_path, run_cli):
    (tmp_path / "run").write_text("a file")
    code, _out, err = run_cli("sim", TASKS / "fire_patrol.yaml", "-o", tmp_path / "run" / "sub", "--quiet")
    assert code == 2, err
    assert "Traceback" not in err and "a file is where a folder should be" in err and "run" in err


@needs_mount
def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    """Writing through a temporary file: the old plan stays whole when the new one cannot be written."""
    out = tmp_path / "out"
    out.mkdir()
    script = (f"mount -t tmpfs -o size=8k tmpfs '{out}' && printf old > '{out}/x.json' && "
              f"python3 -c \"import sys; sys.path[:0] = {sys_path()!r}; "
              f"from runtime.atomic import write_text_atomic as w; w('{out}/x.json', 'y' * 100000)\"; "
              f"cat '{out}/x.json'; ls -a '{out}'")
    proc = subprocess.run(["unshare", "-rm", "sh", "-c", script], capture_output=True, text=True)
    assert "OutputError" in proc.stderr and "the disk is full" in proc.stderr
    assert proc.stdout.startswith("old")
    assert ".tmp" not in proc.stdout


def sys_path() -> list[str]:
    import sys

    return [p for p in sys.path if p]


def test_write_error_names_the_path(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError, match=r"cannot create the folder .*f.*a file is where a folder should be"):
        write_text_atomic(tmp_path / "f" / "plan.json", "{}")
