"""The theorem registry: the thesis theorems are registered once, and a new theorem (a plain
δ-domain Luenberger observer) is one registration away from synth → gain file → verify and the
CLI."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from lmi import certificate as cert
from lmi.core import Design
from lmi.synthesis import ObserverProblem
from sbw_design.cli.app import main
from sbw_design.control.controllers import required_theorem
from sbw_design.design import theorems
from sbw_design.design.gainfile import read_gainfile, write_gainfile
from sbw_design.design.synth import design_verified, sweep
from sbw_design.design.verify import verify_gainfile
from sbw_design.model.plant import builtin


def test_thesis_theorems_registered():
    assert theorems.keys() == ("5.1", "5.2", "5.3")
    assert required_theorem("delta-mpc", "5.3") == "5.1"
    assert required_theorem("delta-mpc", "5.4") == "5.2"
    assert required_theorem("minimax", "5.4") == "5.3"
    with pytest.raises(Exception, match="did you mean '5.2'"):
        theorems.get("5.22")


def _err(model, g):
    return np.atleast_2d(model.A) - np.atleast_2d(g["L"]) @ np.atleast_2d(model.C)


def _check(model, g, *, lyapunov=None, decay=0.0, **_):
    lmis, lyaps = {}, {}
    if lyapunov and "P_o" in lyapunov:
        P = np.asarray(lyapunov["P_o"])
        lmis["observer"] = cert.observer_lmi(model.A, model.C, model.T, g["L"], P, decay)
        lyaps["P_o"] = P
    return cert.generic_certificate("luenberger", _err(model, g), model.T, lmis, lyaps)


def _repaired(model, T, a):
    prob = ObserverProblem(model.A.shape[0], model.C.shape[0], model.C, decay=a.decay)
    L, lyap, info = prob.solve(model.A, T)
    g = {"L": L}
    c = _check(model, g, lyapunov=lyap, decay=a.decay)
    return Design("luenberger", "repaired", "delta", T, g, c, (info,), lyap,
                  {"decay": a.decay, "margin": prob.margin})


TOY = theorems.TheoremSpec(
    key="luenberger", title="δ-domain Luenberger observer", section="toy",
    equations={"error": "δe = (A_δ − L C) e"}, gain_names=("L",),
    gain_shapes=lambda d: {"L": (d.n, d.p)}, error_matrix=_err, check=_check,
    blocks=lambda m, g: (theorems.Block("P_o", _err(m, g), "primal"),),
    printed_obstruction=lambda T, s: None, synth_printed=_repaired, synth_repaired=_repaired,
    forms=("repaired",),
)


def test_toy_theorem_end_to_end(tmp_path, capsys):
    with theorems.registered(TOY), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gf, v = design_verified(builtin("sbw2"), "luenberger", "repaired", 0.01)
        assert v.holds and set(gf.gains) == {"L"}
        f = write_gainfile(tmp_path / "toy.json", gf)
        v2 = verify_gainfile(read_gainfile(f))
        assert v2.holds
        # independent reference: eigenvalues of A_δ − L C by hand
        lam = np.linalg.eigvals(v2.model.A - gf.gains["L"] @ v2.model.C)
        assert np.max(np.abs(1 + 0.01 * lam)) == pytest.approx(v2.spectral_radius, rel=1e-9)
        rows = sweep(builtin("sbw2"), "luenberger", "repaired", [0.01, 0.001])
        assert all(r["holds"] for r in rows)
        out = tmp_path / "cli.json"
        assert main(["synth", "--theorem", "luenberger", "--T", "0.01", "-o", str(out)]) == 0
        assert main(["verify", str(out)]) == 0
        data = json.loads(out.read_text())
        data["gains"]["L"] = [[-1.0], [-1.0]]
        from sbw_design.design.gainfile import digest_of

        data["digest"] = digest_of(data)
        out.write_text(json.dumps(data))
        assert main(["verify", str(out)]) == 4
    assert "luenberger" not in theorems.keys()
    assert main(["verify", str(out)]) == 2  # unregistered again: an unknown theorem


def test_c2delta_once_for_design_once_for_verification(tmp_path, monkeypatch):
    """synth → gain file → codegen runs c2δ once in the design and once in the verifier."""
    import sbw_design.design.synth as synth_mod
    import sbw_design.design.verify as verify_mod
    from sbw_design.model import delta

    calls = []

    def counted(*a, **k):
        calls.append(1)
        return delta.c2delta(*a, **k)

    monkeypatch.setattr(synth_mod, "c2delta", counted)
    monkeypatch.setattr(verify_mod, "c2delta", counted)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["synth", "--theorem", "5.2", "--T", "0.01", "-o", str(tmp_path / "g.json")
                     ]) == 0
        assert len(calls) == 1
        assert main(["codegen", "--gains", str(tmp_path / "g.json"), "--target", "c-float",
                     "-o", str(tmp_path / "c")]) == 0
    assert len(calls) == 2
