"""codegen.atomic: outputs appear complete or not at all, modes follow the umask, and a failed
command leaves every file that existed before it byte-identical."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from codegen.atomic import Outputs, staged_directory, write_bytes, write_directory, write_text
from codegen.exceptions import OutputError
from tests.conftest import file_mode


def _mode(p: Path) -> int:
    return file_mode(p)


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def test_writers_follow_umask(tmp_path, umask022):
    assert _mode(write_text(tmp_path / "a.txt", "x")) == 0o644
    assert _mode(write_bytes(tmp_path / "b.bin", b"x")) == 0o644
    with staged_directory(tmp_path / "rep") as d:
        (d / "sub").mkdir()
        json.dump({"a": 1}, (d / "results.json").open("w"))
        (d / "sub" / "f.md").write_text("x")
    rep = tmp_path / "rep"
    assert _mode(rep) == 0o755 and _mode(rep / "sub") == 0o755
    assert _mode(rep / "results.json") == 0o644 and _mode(rep / "sub" / "f.md") == 0o644
    c = write_directory({"x.c": "int x;\n"}, tmp_path / "cdir")
    assert _mode(c) == 0o755 and _mode(c / "x.c") == 0o644
    os.umask(0o077)
    assert _mode(write_text(tmp_path / "private.txt", "x")) == 0o600


def test_directory_target_refuses_regular_file(tmp_path):
    f = tmp_path / "f"
    f.write_text("keep")
    with pytest.raises(OutputError, match="not a directory"), staged_directory(f, replace=True):
        pass
    assert f.read_text() == "keep"


def test_file_target_that_is_a_directory(tmp_path):
    with pytest.raises(OutputError, match="directory"):
        write_text(tmp_path, "x")


def test_existing_directory_needs_replace(tmp_path):
    write_directory({"a": "1"}, tmp_path / "d")
    with pytest.raises(OutputError, match="exists"):
        write_directory({"a": "2"}, tmp_path / "d", replace=False)
    assert (tmp_path / "d" / "a").read_text() == "1"


def test_failure_while_staging_changes_nothing(tmp_path):
    (tmp_path / "keep.csv").write_bytes(b"old csv")
    write_directory({"x.c": "old"}, tmp_path / "ctrl")
    before = _tree(tmp_path)
    with pytest.raises(RuntimeError), Outputs() as out:
        out.text(tmp_path / "keep.csv", "new csv")
        out.directory(tmp_path / "ctrl", {"x.c": "new"}, replace=True)
        raise RuntimeError("the plot could not be rendered")
    assert _tree(tmp_path) == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_failure_during_commit_restores_every_target(tmp_path, monkeypatch):
    (tmp_path / "a.txt").write_bytes(b"A old")
    (tmp_path / "b.txt").write_bytes(b"B old")
    write_directory({"f": "D old"}, tmp_path / "d")
    before = _tree(tmp_path)
    real = os.replace
    calls = {"n": 0}

    def flaky(src, dst):  # the 6th rename (the last output into place) fails
        calls["n"] += 1
        if calls["n"] == 6:
            raise OSError(28, "No space left on device")
        return real(src, dst)

    monkeypatch.setattr(os, "replace", flaky)
    out = Outputs()
    out.text(tmp_path / "a.txt", "A new")
    out.text(tmp_path / "b.txt", "B new")
    out.directory(tmp_path / "d", {"f": "D new"}, replace=True)
    with pytest.raises(OutputError, match="No space left"):
        out.commit()
    monkeypatch.setattr(os, "replace", real)
    assert _tree(tmp_path) == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_commit_writes_all_outputs(tmp_path):
    with Outputs() as out:
        out.text(tmp_path / "sub" / "a.txt", "A")
        out.data(tmp_path / "b.bin", b"\x00\x01")
        out.directory(tmp_path / "d", {"x/y.txt": "Y"})
    assert (tmp_path / "sub" / "a.txt").read_text() == "A"
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\x01"
    assert (tmp_path / "d" / "x" / "y.txt").read_text() == "Y"


def test_same_target_twice_is_refused(tmp_path):
    out = Outputs()
    out.text(tmp_path / "a", "1")
    with pytest.raises(OutputError, match="twice"):
        out.text(tmp_path / "a", "2")
    out.discard()
    assert not (tmp_path / "a").exists()
