"""Valid v2 gain files of the three theorems, designed once per session."""

from __future__ import annotations

import warnings

import pytest

from sbw_design.design.gainfile import write_gainfile
from sbw_design.design.synth import design
from sbw_design.model.plant import builtin


@pytest.fixture(scope="session")
def valid_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("valid")
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for th in ("5.1", "5.2", "5.3"):
            out[th] = write_gainfile(d / f"g{th}.json", design(builtin("sbw2"), th, "repaired",
                                                               0.01))
    return out
