"""`sbw-design synth` / `verify`: exit codes, files, tampering, thesis gains."""

import json
import warnings

import numpy as np

from sbw_design.cli.app import main
from sbw_design.design.gainfile import GainFile, write_gainfile
from sbw_design.model.delta import c2delta
from sbw_design.model.plant import builtin
from sbw_design.thesis.load import reported_gains


def _thesis_file(plant, theorem: str, T: float, gains) -> GainFile:
    """A v2 file holding the thesis's reported gains (no claims: nothing certified them)."""
    dm = c2delta(plant, T)
    return GainFile(theorem=theorem, form="printed", T=T, plant=plant, gains=gains,
                    delta={k: getattr(dm, k) for k in ("A", "B", "C", "E", "Bt")},
                    design={"decay": 0.0, "decay_rule": "given",
                            "theta": float(np.ravel(gains["theta"])[0]) if "theta" in gains
                            else None, "operator": "delta", "solver": "unknown",
                            "margin": None, "seed": 0, "n_samples": 200})


warnings.simplefilter("ignore")


def test_synth_verify_roundtrip_and_tamper(tmp_path, capsys):
    out = tmp_path / "g.json"
    assert main(["synth", "--theorem", "5.2", "--plant", "sbw2", "--T", "0.01", "-o",
                 str(out)]) == 0
    data = json.loads(out.read_text())
    assert set(data["gains"]) == {"K", "L", "G"} and data["certificate"]["holds"] is True
    assert main(["verify", str(out)]) == 0
    data["gains"]["K"] = (np.array(data["gains"]["K"]) * -20).tolist()  # tamper
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    assert main(["verify", str(bad)]) == 4
    from sbw_design.design.gainfile import digest_of

    data["digest"] = digest_of(data)  # tamper and forge the digest: verification refuses
    bad.write_text(json.dumps(data))
    assert main(["verify", str(bad)]) == 4


def test_synth_gain_names_51_53(tmp_path):
    for th, names in (("5.1", {"L", "Gamma", "theta"}), ("5.3", {"K", "L", "H"})):
        out = tmp_path / f"{th}.json"
        assert main(["synth", "--theorem", th, "--T", "0.001", "-o", str(out)]) == 0
        assert set(json.loads(out.read_text())["gains"]) == names
        assert main(["verify", str(out)]) == 0


def test_printed_exit3_no_file(tmp_path, capsys):
    out = tmp_path / "p.json"
    assert main(["synth", "--theorem", "5.2", "--form", "printed", "--T", "0.01", "-o",
                 str(out)]) == 3
    err = capsys.readouterr().err
    assert "infeasible" in err and "(5-76)" in err and "Ω(3,3)" in err
    assert not out.exists()


def test_bad_input_exit2(tmp_path):
    assert main(["synth", "--theorem", "5.7", "--T", "0.01"]) == 2
    assert main(["synth", "--theorem", "5.2", "--T", "-1"]) == 2
    assert main(["synth", "--theorem", "5.2", "--T", "0.01", "--solver", "mosek"]) == 2


def test_verify_rejects_thesis_53_gains(tmp_path, capsys):
    p = builtin("sbw2")
    c2delta(p, 0.01)
    gf = _thesis_file(p, "5.3", 0.01, dict(reported_gains("5.3", 0.01).gains))
    f = tmp_path / "thesis53.json"
    write_gainfile(f, gf)
    assert main(["verify", str(f)]) == 4
    assert "not δ-stable" in capsys.readouterr().out


def test_sweep_table(capsys):
    assert main(["synth", "--theorem", "5.2", "--sweep-T", "0.1,0.01,0.001,0.0001"]) == 0
    out = capsys.readouterr().out
    assert out.count("certified") == 4 and "not certified" not in out
    for col in ("rho", "1-rho", "min LMI margin", "|K|=", "|L|=", "|G|="):
        assert col in out


def test_sweep_json_sbw6_53():
    """sbw6 Theorem 5.3 (was optimal_inaccurate at 0.1, 0.01, 1e-4): every row certified."""
    rc = main(["synth", "--theorem", "5.3", "--plant", "sbw6", "--sweep-T",
               "0.1,0.01,0.001,0.0001", "--json"])
    assert rc == 0


def test_sweep_infeasible_exit3(capsys):
    assert main(["synth", "--theorem", "5.3", "--form", "printed", "--sweep-T", "0.1,0.01"]) == 3
    assert capsys.readouterr().out.count("infeasible") >= 2


def test_sbw6_53_synth_verify_and_tampered_plant(tmp_path):
    out = tmp_path / "g6.json"
    assert main(["synth", "--theorem", "5.3", "--plant", "sbw6", "--T", "0.0001", "-o",
                 str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["certificate"]["status"] == ["optimal"] * 4
    assert main(["verify", str(out)]) == 0
    # a file whose continuous plant no longer matches its stored δ model is rejected
    from sbw_design.design.gainfile import digest_of

    data["plant"]["name"] = "not-sbw6"
    data["plant"]["continuous"]["A"][0][0] *= 1.01
    data["digest"] = digest_of(data)
    bad = tmp_path / "bad6.json"
    bad.write_text(json.dumps(data))
    assert main(["verify", str(bad)]) == 4


def test_printed_53_exit3_names_block(tmp_path, capsys):
    out = tmp_path / "p53.json"
    assert main(["synth", "--theorem", "5.3", "--form", "printed", "--T", "0.01", "-o",
                 str(out)]) == 3
    err = capsys.readouterr().err
    assert "infeasible" in err and "(5-96)" in err and "slot 3" in err
    assert not out.exists()


def _plant_toml(path, unc_lines):
    p = builtin("sbw2")
    path.write_text(
        'name = "sbw2-unc"\n[continuous]\n'
        f"A = {p.A.tolist()}\nB = {p.B.tolist()}\nC = {p.C.tolist()}\nE = {p.E.tolist()}\n"
        "[uncertainty]\n" + unc_lines)
    return path


def test_53_takes_uncertainty_from_plant_toml(tmp_path):
    """[uncertainty] E1..M3 of the plant file is used (and stored) instead of the default."""
    unc = {"E1": [[0.05]], "M1": [[1.0, 0.5]], "E2": [[0.05], [0.0]], "M2": [[1.0]],
           "E3": [[0.05]], "M3": [[1.0]]}
    toml = _plant_toml(tmp_path / "p.toml", "".join(f"{k} = {v}\n" for k, v in unc.items()))
    out = tmp_path / "g.json"
    assert main(["synth", "--theorem", "5.3", "--plant", str(toml), "--T", "0.01", "-o",
                 str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["plant"]["uncertainty"] == unc
    assert main(["verify", str(out)]) == 0
    # independent sampled check with this uncertainty: ΔK = E1 F M1 etc., |F| ≤ 1 (scalars)
    p = builtin("sbw2")
    dm = c2delta(p, 0.01)
    g = {k: np.array(v) for k, v in data["gains"].items()}
    A, B, C = dm.A, dm.B, dm.C
    for f in (np.linspace(-1, 1, 5)):
        K = g["K"] + f * np.array(unc["E1"]) @ np.array(unc["M1"])
        L = g["L"] - f * np.array(unc["E2"]) @ np.array(unc["M2"])
        H = g["H"] + f * np.array(unc["E3"]) @ np.array(unc["M3"])
        Aerr = np.block([[A - B @ K, -B @ K, -B], [np.zeros((2, 2)), A - L @ C, B],
                         [np.zeros((1, 2)), -H @ C, np.zeros((1, 1))]])
        assert np.abs(np.linalg.eigvals(np.eye(5) + 0.01 * Aerr)).max() < 1


def test_53_bad_uncertainty_shape_exit2(tmp_path, capsys):
    toml = _plant_toml(tmp_path / "bad.toml", "E1 = [[0.05]]\nM1 = [[1.0, 0.5, 2.0]]\n"
                       "E2 = [[0.05], [0.0]]\nM2 = [[1.0]]\nE3 = [[0.05]]\nM3 = [[1.0]]\n")
    assert main(["synth", "--theorem", "5.3", "--plant", str(toml), "--T", "0.01"]) == 2
    assert "uncertainty.M1" in capsys.readouterr().err


def test_verify_thesis_51_52_gains_on_our_sbw6(tmp_path, capsys):
    """The thesis's 6-state gains, checked on *our* sbw6 (not the thesis's unpublished model):
    not δ-stable there (documented as not evidence about the thesis's own model)."""
    p = builtin("sbw6")
    for theorem, T in (("5.1", 0.01), ("5.2", 0.1), ("5.2", 0.01), ("5.2", 0.001)):
        c2delta(p, T)
        gf = _thesis_file(p, theorem, T, dict(reported_gains(theorem, T).gains))
        f = tmp_path / f"thesis{theorem}_{T:g}.json"
        write_gainfile(f, gf)
        assert main(["verify", str(f)]) == 4
        assert "not δ-stable" in capsys.readouterr().out


def test_synth_exit4_no_file_when_recheck_fails(tmp_path, monkeypatch, capsys):
    """Fault injection: the solver's point is perturbed before the (real) numpy re-check, as a
    wrong solver answer would be; synth must exit 4 and write nothing."""
    import lmi.theorem52 as t52

    real = t52.check_theorem52

    def bad_point(Ad, Bd, Cd, T, K, L, G, **kw):
        return real(Ad, Bd, Cd, T, -20 * K, L, G, **kw)

    monkeypatch.setattr(t52, "check_theorem52", bad_point)
    out = tmp_path / "never.json"
    assert main(["synth", "--theorem", "5.2", "--T", "0.01", "--thesis-defaults", "-o",
                 str(out)]) == 4
    assert "certificate does not hold" in capsys.readouterr().err
    assert not out.exists()
    # the plant-aware path re-certifies in the user's coordinates with lmi.certificate
    import lmi.certificate as lc

    monkeypatch.setattr(lc, "check_theorem52", bad_point)
    assert main(["synth", "--theorem", "5.2", "--T", "0.01", "--decay", "30", "-o",
                 str(out)]) == 4
    assert not out.exists()
