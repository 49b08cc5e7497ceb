"""planner.files: the one atomic-write implementation (CONTRACT.md: no half-written files)."""

from __future__ import annotations

import pytest

from planner.files import atomic_path, atomic_write_bytes, atomic_write_text


def test_atomic_writes_replace_whole_files_and_leave_no_temporaries(tmp_path):
    target = tmp_path / "sub" / "a.txt"
    atomic_write_text(target, "first")
    atomic_write_bytes(target, b"second")
    assert target.read_bytes() == b"second"
    with atomic_path(target) as tmp:        # a writer that wants a file name (rerun's save)
        assert tmp.parent == target.parent and tmp != target
        tmp.write_bytes(b"third")
        assert target.read_bytes() == b"second"   # not replaced before the block ends
    assert target.read_bytes() == b"third"
    assert [p.name for p in target.parent.iterdir()] == ["a.txt"]


def test_a_failed_write_keeps_the_old_file(tmp_path):
    target = tmp_path / "a.txt"
    atomic_write_text(target, "old")
    with pytest.raises(RuntimeError, match="writer failed"):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("writer failed")
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["a.txt"]
