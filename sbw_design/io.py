"""Reading input files and converting results to JSON: one home for each.

Writing goes through :class:`codegen.atomic.Outputs` (atomic, all-or-nothing per command);
this module renders what is written (:func:`figure_bytes`, :func:`jsonable`) and reads what
users give (:func:`read_toml`).
"""

from __future__ import annotations

import difflib
import io
import json
import math
import os
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from sbw_design.errors import InputError

__all__ = ["MAX_INPUT_BYTES", "check_keys", "figure_bytes", "jsonable", "nearest",
           "read_input_bytes", "read_json", "read_toml", "reject_bools", "save_figure"]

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


def nearest(key: str, allowed: Any) -> str:
    """``"; did you mean 'X'?"`` for the closest spelling in ``allowed`` (difflib), or ``""``."""
    near = difflib.get_close_matches(str(key), [str(a) for a in allowed], n=1, cutoff=0.5)
    return f"; did you mean {near[0]!r}?" if near else ""


def check_keys(data: Mapping[str, Any], allowed: Any, where: str = "",
               error: type[InputError] = InputError, required: Any = (),
               missing: str = "missing") -> None:
    """Refuse the first key of ``data`` not in ``allowed``, naming it and its nearest valid
    spelling (``fricton`` → ``friction``), then the first key of ``required`` that is absent
    (message ``missing``); ``where`` prefixes the field name."""
    allowed = tuple(allowed)
    for key in data:
        if key not in allowed:
            name = f"{where}.{key}" if where else str(key)
            raise error(name, f"unknown key (allowed: {', '.join(allowed)})"
                              f"{nearest(key, allowed)}")
    for key in required:
        if key not in data:
            raise error(f"{where}.{key}" if where else str(key), missing)


def reject_bools(value: Any, field: str, error: type[InputError] = InputError) -> None:
    """Refuse a boolean anywhere inside ``value`` (``true`` is not the number 1)."""
    if isinstance(value, bool | np.bool_):
        raise error(field, f"must be a number, got the boolean {value!r}")
    if isinstance(value, list | tuple):
        for i, v in enumerate(value):
            reject_bools(v, f"{field}[{i}]", error)


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise ValueError(f"duplicate key {k!r}")
        out[k] = v
    return out


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def read_json(path: str | os.PathLike[str], field: str, what: str = "file",
              error: type[InputError] = InputError) -> tuple[Any, bytes]:
    """(parsed JSON, raw bytes) of a user's JSON file: size/regular-file checks of
    :func:`read_input_bytes`, strict UTF-8, no NaN/Infinity literals, no duplicate keys."""
    raw = read_input_bytes(path, field, what, error)
    try:
        return json.loads(raw.decode("utf-8"), object_pairs_hook=_no_duplicates,
                          parse_constant=_no_constant), raw
    except UnicodeDecodeError as exc:
        raise error(str(path), f"not UTF-8 text ({exc})") from None
    except (ValueError, RecursionError) as exc:
        raise error(str(path), f"not valid JSON ({exc})") from None


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the headless Agg back end (the one way figures are drawn here)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = 110) -> Path:
    """Render ``fig`` (format from the suffix) and write it atomically to ``path``."""
    from codegen.atomic import write_bytes

    return write_bytes(path, figure_bytes(fig, Path(path).suffix or ".png", dpi))
