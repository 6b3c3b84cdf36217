"""Parquet store: atomic parts, fixed schema, dedupe by case_id on write and on read."""

from __future__ import annotations

import math

import pandas as pd

from sbw_design.campaign import store
from sbw_design.campaign.execute import Writer


def row(case_id: str, t: float, mae: float = 0.1, **kw):
    return {"case_id": case_id, "cell_id": "c", "plant": "sbw2", "controller": "pd", "T": 0.01,
            "seed": 0, "bits": None, "mae": mae, "fe_rmse": math.nan, "status": "ok",
            "finished_at": t, "false_alarm": None, **kw}


def test_parts_round_trip_with_the_fixed_schema(tmp_path):
    store.write_part(tmp_path, [row("a", 1.0), row("b", 2.0, bits=16)])
    df = store.read_results(tmp_path)
    assert list(df.columns) == list(store.COLUMNS)
    assert df.set_index("case_id").loc["b", "bits"] == 16
    assert df.set_index("case_id").loc["a", "bits"] is pd.NA
    assert math.isnan(df.loc[0, "fe_rmse"])
    plain = pd.read_parquet(store.results_dir(tmp_path))  # the documented reader
    assert len(plain) == 2 and set(plain["case_id"]) == {"a", "b"}


def test_read_keeps_the_latest_row_per_case(tmp_path):
    store.write_part(tmp_path, [row("a", 1.0, mae=1.0), row("b", 1.0)])
    store.write_part(tmp_path, [row("a", 2.0, mae=2.0)])
    df = store.read_results(tmp_path)
    assert len(df) == 2 and df.set_index("case_id").loc["a", "mae"] == 2.0
    assert store.done_ids(tmp_path) == {"a", "b"}


def test_temporary_and_foreign_files_are_ignored(tmp_path):
    store.write_part(tmp_path, [row("a", 1.0)])
    d = store.results_dir(tmp_path)
    (d / ".part-x.parquet.tmp").write_bytes(b"half a file")  # an interrupted write
    assert len(store.read_results(tmp_path)) == 1
    assert len(pd.read_parquet(d)) == 1


def test_compact_merges_parts_without_loss(tmp_path):
    for i in range(4):
        store.write_part(tmp_path, [row(f"id{i}", float(i)), row("dup", float(i), mae=i)])
    assert len(store.part_files(tmp_path)) == 4
    store.compact(tmp_path)
    assert len(store.part_files(tmp_path)) == 1
    df = store.read_results(tmp_path)
    assert len(df) == 5 and df.set_index("case_id").loc["dup", "mae"] == 3.0
    assert len(pd.read_parquet(store.results_dir(tmp_path))) == 5


def test_no_rows_no_part_and_empty_read(tmp_path):
    assert store.write_part(tmp_path, []) is None
    assert store.read_results(tmp_path).empty
    assert store.done_ids(tmp_path) == set()


def test_writer_skips_ids_already_written_and_flushes_by_count(tmp_path):
    w = Writer(tmp_path, "camp", {"old"}, flush_rows=3, flush_seconds=1e9)
    w.add([row("old", 1.0), row("a", 1.0), row("b", 1.0)])
    assert store.part_files(tmp_path) == []
    w.add([row("a", 2.0), row("c", 1.0, status="error: boom")])
    assert len(store.part_files(tmp_path)) == 1
    w.flush()
    df = store.read_results(tmp_path)
    assert sorted(df["case_id"]) == ["a", "b", "c"] and set(df["campaign"]) == {"camp"}
    assert (w.ok, w.failed) == (2, 1)


def test_columns_converted_at_once_equal_the_value_by_value_conversion():
    import numpy as np
    import pyarrow as pa

    mixed = [row("a", 1.0, bits=np.int64(16), qp_failures=math.nan, false_alarm=np.bool_(True),
                  mae=np.float64(0.5), fx_overflows=pd.NA),
             row("b", 2.0, bits=pd.NA, false_alarm=math.nan, rmse=pd.NA, status=pd.NA),
             {"case_id": "c", "finished_at": 3.0}]  # missing columns are null
    got = store._table(mixed)
    for c in store.COLUMNS:
        typ = store.SCHEMA.field(c).type
        want = pa.array([store._cell(r.get(c), typ) for r in mixed], type=typ).to_pylist()
        have = got.column(c).to_pylist()
        assert [repr(v) for v in have] == [repr(v) for v in want], c  # repr: nan == nan
    assert math.isnan(got.column("fe_rmse")[0].as_py())  # NaN stays NaN in float columns
    assert got.column("qp_failures")[0].as_py() is None  # and is null in integer ones
