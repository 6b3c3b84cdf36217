"""Reading input files and converting results to JSON: one home for each.

Writing goes through :class:`codegen.atomic.Outputs` (atomic, all-or-nothing per command);
this module renders what is written (:func:`figure_bytes`, :func:`jsonable`) and reads what
users give (:func:`read_toml`).
"""

from __future__ import annotations

import io
import math
import os
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from sbw_design.errors import InputError

__all__ = ["MAX_INPUT_BYTES", "figure_bytes", "jsonable", "read_input_bytes", "read_toml",
           "save_figure"]

#: Input files larger than this are refused before parsing (a plant, fault or gain file is a
#: few kB; 10 MB is far above any real one and far below what would exhaust memory).
MAX_INPUT_BYTES = 10 * 1024 * 1024


def jsonable(obj: Any) -> Any:
    """numpy arrays/scalars → lists/floats, mappings → str-keyed dicts, non-finite → None."""
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.bool_ | bool):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        f = float(obj)
        return f if math.isfinite(f) else None
    return obj


def figure_bytes(fig: Any, suffix: str = ".png", dpi: int = 110) -> bytes:
    """Render a matplotlib figure to bytes (format from ``suffix``) and close it."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    try:
        fig.savefig(buf, format=suffix.lstrip(".").lower() or "png", dpi=dpi)
    finally:
        plt.close(fig)
    return buf.getvalue()


def read_input_bytes(path: str | os.PathLike[str], field: str, what: str = "file",
                     error: type[InputError] = InputError) -> bytes:
    """The bytes of a user's input file, refused (``error`` naming ``field``) when missing, not
    a regular file, larger than :data:`MAX_INPUT_BYTES` or unreadable."""
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise error(field, f"{what} {str(p)!r} not found") from None
    except OSError as exc:
        raise error(field, f"{str(p)!r} cannot be read ({exc.strerror or exc})") from None
    if p.is_dir():
        raise error(field, f"{str(p)!r} is a directory, not a {what}")
    if not p.is_file():
        raise error(field, f"{str(p)!r} is not a regular file")
    if st.st_size > MAX_INPUT_BYTES:
        raise error(field, f"{str(p)!r} is {st.st_size} bytes; a {what} is at most "
                           f"{MAX_INPUT_BYTES} bytes")
    try:
        return p.read_bytes()
    except OSError as exc:
        raise error(field, f"{str(p)!r} cannot be read ({exc.strerror or exc})") from None


def read_toml(path: str | os.PathLike[str], field: str, what: str = "file",
              error: type[InputError] = InputError) -> dict[str, Any]:
    """Parse a user's TOML file; bad files raise ``error`` naming ``field`` or the path."""
    raw = read_input_bytes(path, field, what, error)
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise error(str(path), f"not UTF-8 text ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(str(path), f"malformed TOML ({exc})") from None


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = 110) -> Path:
    """Render ``fig`` (format from the suffix) and write it atomically to ``path``."""
    from codegen.atomic import write_bytes

    return write_bytes(path, figure_bytes(fig, Path(path).suffix or ".png", dpi))
