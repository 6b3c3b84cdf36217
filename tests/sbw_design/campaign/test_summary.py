"""Campaign summary labels: one label per grid cell, also when a column mixes nulls and
numbers (``bits = ["float", 16]`` is stored as a nullable integer column)."""

from __future__ import annotations

import pandas as pd

from sbw_design.campaign.summary import labels


def test_labels_of_a_nullable_bits_column() -> None:
    df = pd.DataFrame({"bits": pd.array([None, 16, None, 12], dtype="Int64"),
                       "T": [0.01, 0.01, 0.001, 0.001]})
    got = labels(df, ["bits", "T"]).tolist()
    assert got == ["bits=float, T=0.01", "bits=16, T=0.01", "bits=float, T=0.001",
                   "bits=12, T=0.001"]


def test_no_grid_keys_is_one_cell() -> None:
    df = pd.DataFrame({"mae": [1.0, 2.0]})
    assert labels(df, []).tolist() == ["all", "all"]
