"""The files in ``examples/`` work as their header comments say: every plant loads and shows,
every campaign spec validates (its cases are enumerated, nothing is run here)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sbw_design.campaign.case import enumerate_cases
from sbw_design.campaign.spec import read_spec
from sbw_design.model.plant import plant_from_toml
from tests.conftest import run_cli

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
PLANTS = sorted(p for p in EXAMPLES.glob("*.toml") if "[continuous]" in p.read_text())
SPECS = sorted(p for p in EXAMPLES.glob("*.toml") if p not in PLANTS)


@pytest.mark.parametrize("path", PLANTS, ids=lambda p: p.name)
def test_example_plant_loads_and_shows(path: Path) -> None:
    plant = plant_from_toml(path)
    n = plant.A.shape[0]
    assert plant.B.shape[0] == n and plant.C.shape[1] == n
    assert np.all(np.isfinite(np.linalg.eigvals(plant.A)))
    r = run_cli("plant", "show", str(path), "--T", "0.001")
    assert r.returncode == 0, r.stderr
    assert plant.name in r.stdout


@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.name)
def test_example_campaign_validates(path: Path) -> None:
    spec = read_spec(path)
    cases = enumerate_cases(spec)
    assert len(cases) == spec.seeds * spec.n_points > 0
