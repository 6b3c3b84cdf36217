"""Atomic outputs: every file and directory a command writes appears complete or not at all.

One home for writing files in the project (the C output directories here, gain files, CSV,
plots and reports in :mod:`sbw_design`). :class:`Outputs` stages all outputs of one command in
temporary siblings of their targets and renames them into place only once every one has been
written; if staging or any rename fails, the renames already done are undone, so every file that
existed before the command is left byte-identical. Modes follow the umask like a plain ``open``
or ``mkdir`` (0o666/0o777 & ~umask), not ``mkstemp``'s 0600/0700.

Usage::

    with Outputs() as out:
        out.text("run.csv", csv_text)
        out.data("run.png", png_bytes)
        out.directory("ctrl", {"ctrl.c": c_text, "Makefile": mk}, replace=True)
    # all three are in place here; after an exception none of them changed
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from .exceptions import OutputError

__all__ = ["Outputs", "current_umask", "file_mode", "dir_mode", "write_bytes", "write_text",
           "write_directory", "check_target", "staged_directory"]

PathLike = str | os.PathLike[str]


def current_umask() -> int:
    """The process umask, read from /proc where possible so it is never changed, even briefly."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """Mode of a new regular file under the current umask (0o644 for umask 022)."""
    return 0o666 & ~current_umask()


def dir_mode() -> int:
    """Mode of a new directory under the current umask (0o755 for umask 022)."""
    return 0o777 & ~current_umask()


def check_target(path: PathLike, *, directory: bool = False, replace: bool = True) -> Path:
    """Refuse an output path before any work is done: a directory where a file is asked for, a
    non-directory where a directory is asked for, or an existing target when ``replace`` is
    false (:class:`OutputError` naming the path)."""
    p = Path(path)
    if directory:
        if (p.exists() or p.is_symlink()) and not p.is_dir():
            raise OutputError(str(p), "exists and is not a directory")
        if p.exists() and not replace:
            raise OutputError(str(p), "exists (use --force to replace it)")
    elif p.is_dir():
        raise OutputError(str(p), "is a directory; give a file path")
    return p


def _normalise_modes(root: Path) -> None:
    """Directories to :func:`dir_mode`, files to :func:`file_mode` (executables keep x bits)."""
    fmode, dmode = file_mode(), dir_mode()
    os.chmod(root, dmode)
    for dirpath, dirnames, filenames in os.walk(root):
        for d in dirnames:
            p = os.path.join(dirpath, d)
            if not os.path.islink(p):
                os.chmod(p, dmode)
        for f in filenames:
            p = os.path.join(dirpath, f)
            if not os.path.islink(p):
                os.chmod(p, dmode if os.stat(p).st_mode & 0o100 else fmode)


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


@dataclass
class _Staged:
    target: Path
    tmp: Path
    is_dir: bool


class Outputs:
    """A transaction over the outputs of one command (see the module docstring)."""

    def __init__(self) -> None:
        self._staged: list[_Staged] = []

    # ---------------------------------------------------------------- staging
    def _parent(self, target: Path) -> None:
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(str(target), f"cannot be written ({exc.strerror or exc})") from None
        if any(s.target == target for s in self._staged):
            raise OutputError(str(target), "is written twice by the same command")

    def data(self, path: PathLike, payload: bytes) -> Path:
        """Stage ``payload`` for the file ``path``; returns the target path."""
        target = check_target(path)
        self._parent(target)
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp",
                                       dir=target.parent)
        except OSError as exc:
            raise OutputError(str(target), f"cannot be written ({exc.strerror or exc})") from None
        self._staged.append(_Staged(target, Path(tmp), False))
        with os.fdopen(fd, "wb") as fh:
            fh.write(payload)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, file_mode())
        return target

    def text(self, path: PathLike, text: str) -> Path:
        """Stage UTF-8 ``text`` for the file ``path``."""
        return self.data(path, text.encode("utf-8"))

    def directory(self, path: PathLike, files: Mapping[str, str | bytes] | None = None, *,
                  replace: bool = False, fill: Callable[[Path], None] | None = None) -> Path:
        """Stage the directory ``path``: ``files`` (relative name → text or bytes) and/or what
        ``fill(tmpdir)`` writes. An existing directory is replaced only when ``replace``."""
        target = check_target(path, directory=True, replace=replace)
        self._parent(target)
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
        self._staged.append(_Staged(target, tmp, True))
        for name, content in (files or {}).items():
            f = tmp / name
            f.parent.mkdir(parents=True, exist_ok=True)
            if isinstance(content, bytes):
                f.write_bytes(content)
            else:
                f.write_text(content, encoding="utf-8")
        if fill is not None:
            fill(tmp)
        _normalise_modes(tmp)
        return target

    # ---------------------------------------------------------------- commit / discard
    def discard(self) -> None:
        """Remove every staged temporary; targets are untouched."""
        for s in self._staged:
            if s.is_dir:
                shutil.rmtree(s.tmp, ignore_errors=True)
            else:
                s.tmp.unlink(missing_ok=True)
        self._staged.clear()

    def commit(self) -> list[Path]:
        """Rename every staged output into place; on any failure undo the renames done so far
        (old targets restored byte-identical) and raise :class:`OutputError`."""
        done: list[tuple[_Staged, Path | None]] = []
        try:
            for s in self._staged:
                backup = None
                if s.target.exists() or s.target.is_symlink():
                    backup = s.target.with_name(f".{s.target.name}.old-{os.getpid()}")
                    os.replace(s.target, backup)
                done.append((s, backup))
                os.replace(s.tmp, s.target)
        except OSError as exc:
            self._undo(done)
            self.discard()
            raise OutputError(str(done[-1][0].target if done else "output"),
                              f"cannot be written ({exc.strerror or exc})") from None
        for _, backup in done:
            if backup is not None:
                _remove(backup)
        self._staged.clear()
        return [s.target for s, _ in done]

    @staticmethod
    def _undo(done: list[tuple[_Staged, Path | None]]) -> None:
        for s, backup in reversed(done):
            if not s.tmp.exists():  # its rename happened: remove the new output
                _remove(s.target)
            if backup is not None:
                os.replace(backup, s.target)

    def __enter__(self) -> Outputs:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.discard()


def write_bytes(path: PathLike, payload: bytes) -> Path:
    """One file, atomically (temporary sibling + rename)."""
    with Outputs() as out:
        return out.data(path, payload)


def write_text(path: PathLike, text: str) -> Path:
    """One UTF-8 text file, atomically."""
    return write_bytes(path, text.encode("utf-8"))


def write_directory(files: Mapping[str, str | bytes], out_dir: PathLike, *,
                    replace: bool = True) -> Path:
    """One directory of ``files`` (name → content), atomically; an existing one is replaced."""
    with Outputs() as out:
        return out.directory(out_dir, files, replace=replace)


@contextmanager
def staged_directory(path: PathLike, *, replace: bool = False) -> Iterator[Path]:
    """Build a directory in a temporary sibling (yielded) and swap it into place on success;
    if the body raises, the previous ``path`` (if any) is untouched."""
    out = Outputs()
    holder: list[Path] = []
    try:
        out.directory(path, replace=replace, fill=holder.append)
        yield holder[0]
        _normalise_modes(holder[0])
    except BaseException:
        out.discard()
        raise
    out.commit()
