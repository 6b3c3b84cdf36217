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


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` via a temporary file in the same directory and a rename."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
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
    untouched. An existing ``path`` is replaced only when ``force`` is true.
    """
    target = Path(path)
    if target.exists() and not force:
        raise FileExistsError(f"{target} exists (use --force to replace it)")
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        yield tmp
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
