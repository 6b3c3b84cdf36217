"""Atomic file and directory writes: a reader never sees a half-written output."""

from __future__ import annotations

import os
import shutil
import tempfile
import tomllib
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any


def current_umask() -> int:
    """The process umask (read without changing it where /proc allows)."""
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
    """Mode of a newly created regular file under the current umask (0o644 for umask 022)."""
    return 0o666 & ~current_umask()


def dir_mode() -> int:
    """Mode of a newly created directory under the current umask (0o755 for umask 022)."""
    return 0o777 & ~current_umask()


def check_output_file(path: str | os.PathLike[str] | None, field: str) -> None:
    """Refuse (InputError naming ``field``) an output file path that is an existing directory,
    so a command fails before doing its work rather than when it writes."""
    from sbw_design.errors import InputError

    if path is not None and Path(path).is_dir():
        raise InputError(field, f"{path} is a directory; give a file path")


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` via a temporary file in the same directory and a rename.

    The file gets the mode a plain ``open`` would give (0o666 & ~umask), not mkstemp's 0600.
    An existing directory at ``path`` (or an unwritable place) raises InputError naming it.
    """
    from sbw_design.errors import InputError

    target = Path(path)
    if target.is_dir():
        raise InputError(str(target), "is a directory; give a file path")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise InputError(str(target), f"cannot be written ({exc.strerror or exc})") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, file_mode())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = 110) -> Path:
    """Render a matplotlib figure (format from the suffix, PNG by default), close it and write
    it atomically to ``path``."""
    import io

    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format=Path(path).suffix.lstrip(".").lower() or "png", dpi=dpi)
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Text version of :func:`atomic_write_bytes` (UTF-8)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


@contextmanager
def atomic_directory(path: str | os.PathLike[str], *, force: bool = False) -> Iterator[Path]:
    """Build a directory in a temporary sibling and swap it into place on success.

    If the body raises, the temporary directory is removed and any previous ``path`` is left
    untouched. An existing ``path`` is replaced only when ``force`` is true, and only when it is
    a directory (a regular file there raises InputError: it is never deleted). The directory
    gets mode 0o777 & ~umask (not mkdtemp's 0700) and the files inside it normalised to
    0o666 & ~umask before the swap.
    """
    from sbw_design.errors import InputError

    target = Path(path)
    if target.exists() and not force:
        raise FileExistsError(f"{target} exists (use --force to replace it)")
    if (target.exists() or target.is_symlink()) and not target.is_dir():
        raise InputError(str(target), "exists and is not a directory")
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        yield tmp
        _normalise_modes(tmp)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if target.exists():
        old = target.with_name(f".{target.name}.old-{os.getpid()}")
        os.replace(target, old)
    os.replace(tmp, target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _normalise_modes(root: Path) -> None:
    """chmod ``root`` and every directory below it to :func:`dir_mode` and every regular file
    to :func:`file_mode` (executable files keep their x bits, masked by the umask)."""
    fmode, dmode = file_mode(), dir_mode()
    os.chmod(root, dmode)
    for dirpath, dirnames, filenames in os.walk(root):
        for d in dirnames:
            p = os.path.join(dirpath, d)
            if not os.path.islink(p):
                os.chmod(p, dmode)
        for f in filenames:
            p = os.path.join(dirpath, f)
            if os.path.islink(p):
                continue
            executable = os.stat(p).st_mode & 0o100
            os.chmod(p, dmode if executable else fmode)


def read_toml(path: str | os.PathLike[str], field: str, what: str = "file",
              error: type[Exception] | None = None) -> dict[str, Any]:
    """Parse a TOML file; a missing, unreadable or malformed file raises ``error`` (an
    :class:`~sbw_design.errors.InputError` subclass) naming ``field`` (missing) or the path."""
    from sbw_design.errors import InputError

    err = error or InputError
    p = Path(path)
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise err(field, f"{what} {str(p)!r} not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise err(str(p), f"malformed TOML ({exc})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise err(str(p), f"cannot be read ({exc})") from None
