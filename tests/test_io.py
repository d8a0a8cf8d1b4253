"""Atomic writes: whole files or the old one, usual permissions, no temp files left."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np
import pytest

from reach.io import atomic_write_bytes, atomic_write_npz, atomic_write_text


def test_a_failed_write_keeps_the_old_file(tmp_path: Path) -> None:
    target = tmp_path / "f.txt"
    atomic_write_text(target, "old")

    class Unsavable:
        def __array__(self, dtype=None, copy=None):  # type: ignore[no-untyped-def]
            raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        atomic_write_npz(target, {"a": np.zeros(3), "b": Unsavable()})
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["f.txt"], "no temp file left behind"


def test_permissions_follow_the_umask(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        path = atomic_write_bytes(tmp_path / "a" / "b.bin", b"x")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644


def test_npz_round_trip_without_pickle(tmp_path: Path) -> None:
    arrays = {"a": np.arange(5, dtype=np.uint8), "b": np.array("text")}
    path = atomic_write_npz(tmp_path / "x.npz", arrays)
    with np.load(path, allow_pickle=False) as data:
        assert np.array_equal(data["a"], arrays["a"]) and str(data["b"]) == "text"
