"""Campaign results as an append-only Parquet dataset, ``DIR/results.parquet/``.

Each flush writes one part file ``part-<time>-<random>.parquet`` with the fixed schema
:data:`SCHEMA` to a hidden temporary name in the dataset directory (ignored by readers:
pyarrow skips names starting with "." or "_"), fsyncs it and renames it into place, so a
reader (``pandas.read_parquet(DIR / "results.parquet")``) sees whole parts only and an
interrupted campaign keeps every part already written. Rows are deduplicated by ``case_id``
on write (the writer skips ids it has written or found) and on read (:func:`read_results`
keeps the latest row per id). :func:`compact` merges the parts into one, atomically enough:
the merged part is in place before the old ones are removed, and a crash in between leaves
only duplicates, which reading removes.
"""

from __future__ import annotations

import os
import secrets
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

__all__ = ["SCHEMA", "COLUMNS", "results_dir", "write_part", "read_results", "done_ids",
           "compact", "part_files"]

_S, _F, _I, _B = pa.string(), pa.float64(), pa.int64(), pa.bool_()
#: one row per case (units: T, duration, detection_*, runtime_s in s; metrics in rad / V)
SCHEMA = pa.schema([
    ("case_id", _S), ("cell_id", _S), ("campaign", _S), ("plant", _S), ("controller", _S),
    ("scheme", _S), ("scenario", _S), ("section", _S), ("T", _F), ("duration", _F),
    ("Ny", _I), ("Nu", _I), ("lam", _F), ("bits", _I), ("engine", _S), ("qp", _S),
    ("qp_iters", _I), ("qp_restart", _I), ("seed", _I), ("draw_a", _F), ("draw_b", _F),
    ("draw_friction", _F), ("draw_fault_scale", _F), ("draw_fault_shift", _F),
    ("noise_seed", _I), ("mae", _F), ("rmse", _F), ("sd", _F), ("steering_performance", _F),
    ("fe_rmse", _F), ("detection_time", _F), ("detection_delay", _F), ("false_alarm", _B),
    ("u_max_abs", _F), ("du_max_abs", _F), ("qp_failures", _I), ("nonfinite_u", _I),
    ("fx_overflows", _I), ("steps", _I), ("status", _S), ("runtime_s", _F),
    ("tool_version", _S), ("worker", _S), ("finished_at", _F), ("definition", _S),
])
COLUMNS = tuple(SCHEMA.names)
_PREFIX = "part-"
#: integer and boolean columns read as pandas' nullable dtypes (bits is null for float64)
_NULLABLE = {pa.int64(): pd.Int64Dtype(), pa.bool_(): pd.BooleanDtype()}


def results_dir(out_dir: str | Path) -> Path:
    """``DIR/results.parquet`` (a dataset directory)."""
    return Path(out_dir) / "results.parquet"


def part_files(out_dir: str | Path) -> list[Path]:
    """The complete part files, oldest first."""
    d = results_dir(out_dir)
    if not d.is_dir():
        return []
    return sorted(p for p in d.iterdir() if p.name.startswith(_PREFIX)
                  and p.suffix == ".parquet")


def _cell(v: Any, typ: pa.DataType) -> Any:
    """A value for a column of type ``typ``: missing (None, pandas NA, NaN in an integer or
    boolean column) → null; numpy scalars → Python."""
    if v is None or v is pd.NA:
        return None
    if isinstance(v, float) and v != v and not pa.types.is_floating(typ):
        return None
    return v.item() if hasattr(v, "item") else v


def _column(values: list[Any], typ: pa.DataType) -> pa.Array:
    """One column as :func:`_cell` defines its values, converted by pyarrow in one call (NaN
    is null except in float columns); value by value only when pyarrow refuses the list (a
    pandas NA in a float or string column)."""
    try:
        return pa.array(values, type=typ, from_pandas=not pa.types.is_floating(typ))
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        return pa.array([_cell(v, typ) for v in values], type=typ)


def _table(rows: Iterable[Mapping[str, Any]]) -> pa.Table:
    rows = list(rows)
    return pa.table({c: _column([r.get(c) for r in rows], SCHEMA.field(c).type)
                     for c in COLUMNS}, schema=SCHEMA)


def write_part(out_dir: str | Path, rows: list[Mapping[str, Any]]) -> Path | None:
    """Write ``rows`` as one new part (temp name, fsync, rename); None when empty."""
    if not rows:
        return None
    d = results_dir(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    name = f"{_PREFIX}{time.time_ns():020d}-{secrets.token_hex(4)}.parquet"
    tmp = d / f".{name}.tmp"
    try:
        pq.write_table(_table(rows), tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, d / name)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return d / name


def read_results(out_dir: str | Path, *, columns: list[str] | None = None) -> pd.DataFrame:
    """All rows, the latest per ``case_id`` (by ``finished_at``); empty frame if none."""
    parts = part_files(out_dir)
    cols = list(columns) if columns else list(COLUMNS)
    need = list(dict.fromkeys([*cols, "case_id", "finished_at"]))
    if not parts:
        return _table([]).to_pandas(types_mapper=_NULLABLE.get)[cols]
    table = pq.ParquetDataset([str(p) for p in parts], schema=SCHEMA).read(columns=need)
    df = table.to_pandas(types_mapper=_NULLABLE.get)
    df = df.sort_values("finished_at", kind="stable").drop_duplicates("case_id", keep="last")
    return df[cols].reset_index(drop=True)


def done_ids(out_dir: str | Path, *, ok_only: bool = False) -> set[str]:
    """Ids of the cases with a row (only those with status "ok" when ``ok_only``)."""
    df = read_results(out_dir, columns=["case_id", "status"])
    if ok_only:
        df = df[df["status"] == "ok"]
    return set(df["case_id"])


def compact(out_dir: str | Path) -> Path | None:
    """Merge all parts into one (deduplicated); no-op with fewer than two parts."""
    parts = part_files(out_dir)
    if len(parts) < 2:
        return None
    df = read_results(out_dir)
    new = write_part(out_dir, df.to_dict("records"))
    for p in parts:
        p.unlink(missing_ok=True)
    return new
