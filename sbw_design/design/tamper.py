"""Tamper study of gain files: mutate every field of valid files, feed each mutant to every
command's gate, count what is refused (the test suite and the report read :func:`summary`).

A mutation edits the parsed JSON of a valid v2 file at one path: a value (numbers scaled,
negated, zeroed, made huge, text, boolean, null; strings emptied or altered; lists shortened,
lengthened, nested deeper), a deletion, an added (misspelt) key, or a relabelling (T, theorem,
plant name). Each is tried twice: with the stale digest (must be refused as "edited after
synthesis") and with a recomputed digest (an edit that also forges the digest: must be refused
by the structural checks or by verification from first principles).

*Meaning-preserving* mutations, accepted and listed: text-level edits that parse to the same
JSON value (key order, whitespace, number spelling ``0.01`` → ``1e-2``), and, with a
recomputed digest, edits of the informational records ``certificate`` (the solver's report)
and ``provenance`` that the structural checks let through (mutated at their top two levels),
and of ``design.margin`` (a record of the solver's strictness margin) and, for theorems without
a robustness claim, ``design.seed``/``design.n_samples``: the verifier never reads them to
decide, which the study checks by comparing the verification (holds, ρ, α*, margins) with the
unmutated file's; and renaming a built-in plant to a name that is not built in (recomputed
digest): the plant keeps its dynamics and is no longer claimed to be the built-in. Edits that
leave a value as it was (0 → 0.0) are not mutations and are skipped. Anything else accepted
counts as ``accepted`` (must be zero).
"""

from __future__ import annotations

import copy
import json
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sbw_design.design.gainfile import canonical, digest_of
from sbw_design.errors import SbwError

__all__ = ["Mutation", "mutations", "text_mutations", "Gate", "gates", "run", "summary",
           "NEUTRAL_PREFIXES"]

#: paths (dotted, JSON) whose edits with a recomputed digest leave the meaning unchanged
NEUTRAL_PREFIXES = ("certificate", "provenance")
#: design settings that record how the solve was run and that the verifier does not use
#: (solver strictness margin; the sampling settings of a theorem without a robustness claim)
RECORD_SETTINGS = ("design.margin", "design.seed", "design.n_samples")


@dataclass(frozen=True)
class Mutation:
    """One edit of a gain-file dict: ``path`` (dotted), ``kind``, and the edit itself."""

    path: str
    kind: str
    edit: Callable[[Any], Any]


def _leaves(obj: Any, path: str = "") -> Iterator[tuple[str, Any, Any, Any]]:
    """(path, container, key, value) of every value in ``obj`` (depth first)."""
    items = obj.items() if isinstance(obj, dict) else enumerate(obj)
    for k, v in list(items):
        p = f"{path}.{k}" if path else str(k)
        yield p, obj, k, v
        if isinstance(v, dict | list):
            yield from _leaves(v, p)


def _values(v: Any) -> list[tuple[str, Any]]:
    if isinstance(v, bool):
        return [("flip", not v), ("number", 1)]
    if isinstance(v, int | float):
        return [("scale", v * 1.001 + 1e-3), ("negate", -v - 1.0), ("zero", 0.0),
                ("huge", 1e308), ("text", "1.0x"), ("bool", True), ("null", None)]
    if isinstance(v, str):
        return [("alter", v + "x"), ("empty", ""), ("number", 1.0), ("null", None)]
    if isinstance(v, list):
        out: list[tuple[str, Any]] = [("empty", [])]
        if v:
            out += [("drop", v[:-1]), ("extend", v + [copy.deepcopy(v[-1])]),
                    ("nest", [v])]
        return out
    if isinstance(v, dict):
        return [("empty", {}), ("list", [])]
    return [("value", 0.0)]


def _set(container: Any, key: Any, value: Any) -> Callable[[Any], Any]:
    return lambda _d: container.__setitem__(key, value)


def mutations(data: dict[str, Any], *, rng: np.random.Generator | None = None,
              max_per_path: int | None = None) -> Iterator[tuple[Mutation, dict[str, Any]]]:
    """Every mutation of ``data`` as (Mutation, mutated copy); ``max_per_path`` (with
    ``rng``) samples that many value edits per path."""
    def fresh() -> tuple[dict[str, Any], list[tuple[str, Any, Any, Any]]]:
        d = copy.deepcopy(data)
        return d, list(_leaves(d))

    base = list(_leaves(data))
    for i, (path, _c, _k, v) in enumerate(base):
        if path.startswith(("certificate.", "provenance.")) and path.count(".") > 1:
            continue  # inside the informational records: their top level stands for them
        vals = _values(v)
        if max_per_path is not None and rng is not None and len(vals) > max_per_path:
            vals = [vals[j] for j in sorted(rng.choice(len(vals), max_per_path, replace=False))]
        for kind, new in vals:
            if canonical(new) == canonical(v):
                continue  # not an edit
            d, leaves = fresh()
            _, c, k, _ = leaves[i]
            c[k] = copy.deepcopy(new)
            yield Mutation(path, f"value:{kind}", _set(c, k, new)), d
        d, leaves = fresh()
        _, c, k, _ = leaves[i]
        if isinstance(c, dict):
            del c[k]
            yield Mutation(path, "delete", lambda _d: None), d
        elif len(c) > 1:
            c.pop(k)
            yield Mutation(path, "delete", lambda _d: None), d
        if isinstance(v, dict):
            d, leaves = fresh()
            target = leaves[i][3]
            name = (next(iter(v)) + "x") if v else "extra"
            target[name] = 0.0
            yield Mutation(f"{path}.{name}", "add", lambda _d: None), d
    for key, new in (("T", data["T"] * 10.0), ("T", data["T"] / 10.0),
                     ("theorem", "5.2" if data["theorem"] != "5.2" else "5.1"),
                     ("theorem", "5.3" if data["theorem"] != "5.3" else "5.1")):
        d = copy.deepcopy(data)
        d[key] = new
        yield Mutation(key, "relabel", lambda _d: None), d
    for name in ("sbw6", "sbw2", "myplant"):
        if name != data["plant"]["name"]:
            d = copy.deepcopy(data)
            d["plant"]["name"] = name
            yield Mutation("plant.name", f"relabel:{name}", lambda _d: None), d
    d = copy.deepcopy(data)
    d["extra_field"] = 1
    yield Mutation("extra_field", "add", lambda _d: None), d


def text_mutations(text: str) -> Iterator[tuple[str, str]]:
    """Text-level edits that keep the parsed JSON value (meaning-preserving by construction)."""
    data = json.loads(text)
    yield "compact whitespace", json.dumps(data, separators=(",", ":"))
    yield "indent 7", json.dumps(data, indent=7)
    yield "reversed key order", json.dumps(_reverse(data), indent=1)
    yield "sorted key order", json.dumps(data, sort_keys=True)
    yield "number spelling 0.01 -> 1e-2", text.replace('"T": 0.01', '"T": 1e-2')
    yield "trailing newlines", text + "\n\n"


def _reverse(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _reverse(obj[k]) for k in reversed(list(obj))}
    if isinstance(obj, list):
        return [_reverse(v) for v in obj]
    return obj


@dataclass(frozen=True)
class Gate:
    """A command's entry point as the CLI calls it: ``run(path)`` raises when it refuses."""

    command: str
    run: Callable[[Path], Any]


def gates(theorem: str) -> tuple[Gate, ...]:
    """The gain-file entry points of verify, codegen, step, simulate, wordlength."""
    from mpc_qp.settings import MPCSettings
    from sbw_design.control.assemble import controller_program, trusted_gainfile
    from sbw_design.design.gainfile import load_gainfile
    from sbw_design.design.verify import verify_gainfile
    from sbw_design.errors import VerificationFailed

    def verify(p: Path) -> Any:
        v = verify_gainfile(load_gainfile(p)[0])
        if not v.holds:
            raise VerificationFailed("; ".join(v.reasons))
        return v

    s = MPCSettings()
    return (Gate("verify", verify),
            Gate("codegen", lambda p: controller_program(p, None, None, None, s, 40, 10)),
            Gate("step", lambda p: controller_program(p, None, None, None, s, 40, 10,
                                                      nothing="no output written")),
            Gate("simulate", lambda p: trusted_gainfile(p, nothing="nothing run")),
            Gate("wordlength", lambda p: trusted_gainfile(p, nothing="nothing run")))


def _fingerprint(v: Any) -> tuple[Any, ...]:
    rob = None if v.robust is None else (v.robust["worst_sampled_radius"],
                                         v.robust["n_samples"], v.robust["seed"])
    return (v.holds, round(v.spectral_radius, 12), round(v.decay_achieved, 9),
            tuple(sorted((k, round(x, 9)) for k, x in v.margins.items())), rob)


def _neutral(mut: Mutation) -> bool:
    if mut.path == "plant.name" and mut.kind in ("relabel:myplant", "value:alter"):
        return True  # a label: same dynamics, no longer claimed to be the built-in
    if mut.path in RECORD_SETTINGS:
        return True
    return any(mut.path == p or mut.path.startswith(p + ".") for p in NEUTRAL_PREFIXES)


def run(files: dict[str, Path], workdir: Path, *, max_per_path: int | None = None,
        seed: int = 0, full_gates_every: int = 1) -> dict[str, Any]:
    """Run the study on valid gain files ``{theorem: path}``; returns the summary counts and
    any accepted mutant (must be none). Every stale-digest mutant goes through all five gates;
    a re-digested one through ``verify`` and every ``full_gates_every``-th through all five."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    out: dict[str, Any] = {"mutations": 0, "gate_runs": 0, "refused": 0, "neutral_accepted": 0,
                           "accepted": 0, "accepted_cases": [], "neutral_cases": [],
                           "by_theorem": {}}
    for theorem, path in files.items():
        text = path.read_text()
        data = json.loads(text)
        gs = gates(theorem)
        ref = _fingerprint(gs[0].run(path))
        per = {"mutations": 0, "refused": 0, "neutral_accepted": 0, "accepted": 0}
        count = 0
        for mut, mutant in mutations(data, rng=rng, max_per_path=max_per_path):
            variants = ("stale digest",) if mut.path.startswith("digest") else \
                ("stale digest", "recomputed digest")
            for variant in variants:
                m = copy.deepcopy(mutant)
                if variant == "recomputed digest":
                    try:
                        m["digest"] = digest_of(m)
                    except (TypeError, ValueError):
                        pass
                f = workdir / f"m{count}.json"
                f.write_text(json.dumps(m, allow_nan=True))
                count += 1
                chosen = gs if variant == "stale digest" or count % full_gates_every == 0 \
                    else gs[:1]
                _one(out, per, theorem, f"{mut.path} [{mut.kind}, {variant}]", chosen, f, ref,
                     neutral=variant == "recomputed digest" and _neutral(mut))
        for name, t in text_mutations(text):
            f = workdir / f"t{count}.json"
            f.write_text(t)
            count += 1
            _one(out, per, theorem, f"text: {name}", gs, f, ref, neutral=True)
        out["by_theorem"][theorem] = per
    out["seconds"] = round(time.perf_counter() - t0, 2)
    return out


def _one(out: dict[str, Any], per: dict[str, int], theorem: str, label: str,
         chosen: tuple[Gate, ...], f: Path, ref: tuple[Any, ...], *, neutral: bool) -> None:
    out["mutations"] += 1
    per["mutations"] += 1
    results = []
    for g in chosen:
        out["gate_runs"] += 1
        try:
            r = g.run(f)
        except SbwError:
            results.append(None)
            continue
        results.append(r)
    if all(r is None for r in results):
        out["refused"] += 1
        per["refused"] += 1
        return
    v = results[0]  # the verify gate's Verification
    if neutral and all(r is not None for r in results) and _fingerprint(v) == ref:
        out["neutral_accepted"] += 1
        per["neutral_accepted"] += 1
        out["neutral_cases"].append(f"{theorem} {label}")
        return
    out["accepted"] += 1
    per["accepted"] += 1
    out["accepted_cases"].append(f"{theorem} {label}")


def summary(workdir: Path | None = None, *, T: float = 0.01, max_per_path: int | None = 1,
            seed: int = 0, full_gates_every: int = 10) -> dict[str, Any]:
    """Design the three repaired sbw2 files at T, run the study, return the counts (about a
    minute; the test suite runs a larger mutation set)."""
    import tempfile
    import warnings

    from sbw_design.design.gainfile import write_gainfile
    from sbw_design.design.synth import design
    from sbw_design.model.plant import builtin

    with tempfile.TemporaryDirectory() as tmp:
        wd = Path(workdir or tmp)
        files = {}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for th in ("5.1", "5.2", "5.3"):
                files[th] = write_gainfile(wd / f"valid{th}.json",
                                           design(builtin("sbw2"), th, "repaired", T))
        return run(files, wd, max_per_path=max_per_path, seed=seed,
                   full_gates_every=full_gates_every)
