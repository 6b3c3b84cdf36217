"""Worker-side memo: built once per key, least recently used dropped beyond its size."""

from __future__ import annotations

import pytest

from sbw_design.campaign.memo import BoundedMemo


def test_built_once_per_key_and_bounded_least_recently_used_first():
    m, built = BoundedMemo(2), []

    def build(k):
        return lambda: built.append(k) or f"v{k}"

    assert m.get("a", build("a")) == "va" and m.get("a", build("a")) == "va"
    m.get("b", build("b"))
    m.get("a", build("a"))  # a is now the most recent
    m.get("c", build("c"))  # drops b
    assert built == ["a", "b", "c"] and len(m) == 2
    assert "a" in m and "b" not in m and "c" in m
    m.get("b", build("b"))
    assert built == ["a", "b", "c", "b"]
    with pytest.raises(ValueError):
        BoundedMemo(0)


def test_a_failed_verification_is_remembered_and_raised_every_time(monkeypatch):
    import sbw_design.design.synth as synth
    from sbw_design.campaign import designs
    from sbw_design.errors import VerificationFailed

    calls = []

    class Cert:
        holds, reasons = False, ["P not positive definite"]

    monkeypatch.setattr(synth, "verify_gainfile", lambda gf: calls.append(gf) or Cert())
    monkeypatch.setattr(designs, "gainfile_from_dict",
                        lambda d: type("G", (), {"theorem": "5.2", "T": 0.01, "gains": {}})())
    monkeypatch.setattr(designs, "_VERIFIED", BoundedMemo(4))
    for _ in range(3):
        with pytest.raises(VerificationFailed, match="P not positive definite"):
            designs.verified_gains('{"x": 1}')
    assert len(calls) == 1
