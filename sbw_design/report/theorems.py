"""Report sections for Theorems 5.1, 5.2 and 5.3 (thesis §5.3, §5.4, §5.5).

One section per theorem: the printed form (solved, or the structural proof of infeasibility),
the repaired form on sbw2 (and sbw6 in the full run) at every sampling period with the
solver-independent certificate, δ-plane poles of the error dynamics (5-3)/(5-40)/(5-87) with the
stability circle |1 + Tγ| = 1, frequency responses of the designed loops (python-control), and
the thesis's reported gains with what ``verify`` says about them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sbw_design.design import theorems as _registry
from sbw_design.report.doc import Check, Figure, Para, Section, Table

TITLES = {s.key: s.title for s in _registry.specs()}
ERROR_EQ = {s.key: s.equations["error"] for s in _registry.specs()}
PRINTED_EXPECTED_INFEASIBLE = {s.key: s.printed_expected_infeasible for s in _registry.specs()}
# 5.1 as printed: 1 + T·ε₃ = 0 at the thesis's ε₃ = −100, T = 0.01 s (spec ch5-thm51 §3);
# 5.2: Ω(3,3) ⪰ 0 (ch5-thm52); 5.3: Σ(1,1) slot 3 = 0 (ch5-thm53).


def _g(x: float) -> str:
    return f"{x:.4g}"


def error_matrix(theorem: str, model: Any, gains: dict[str, np.ndarray]) -> np.ndarray:
    """A_err of the theorem's error dynamics (lmi.certificate's sign contract)."""
    spec = _registry.get(theorem)
    return spec.error_matrix(model, spec.canonical(gains))


def fault_estimator_ss(theorem: str, model: Any, gains: dict[str, np.ndarray]) -> Any:
    """q-domain system f → f̂ of the designed observer (discrete time, dt = T).

    In error coordinates e_x = x − x̂ (the plant's own modes cancel from f → f̂):
    e_x⁺ = (A_q − T L C) e_x + E_q (f − f̂);  f̂⁺ = f̂ + T·δf̂ with δf̂ = θ f̂ − Γ C e_x (5-3) or
    G C e_x (5-40) / H C e_x (5-87): the same updates sbw_design.control.controllers builds.
    """
    import control

    q, T = model.shift(), model.T
    n = q.A.shape[0]
    L = np.asarray(gains["L"]).reshape(n, 1)
    if theorem == "5.1":
        th = float(np.asarray(gains["theta"]).ravel()[0])
        rate_e, rate_f = -np.asarray(gains["Gamma"]).reshape(1, 1), th
    else:
        rate_e, rate_f = np.asarray(gains["G" if theorem == "5.2" else "H"]).reshape(1, 1), 0.0
    A = np.block([[q.A - T * L @ q.C, -q.E],
                  [T * rate_e @ q.C, np.array([[1.0 + T * rate_f]])]])
    B = np.vstack([q.E, np.zeros((1, 1))])
    C = np.hstack([np.zeros((1, n)), np.ones((1, 1))])
    return control.ss(A, B, C, np.zeros((1, 1)), dt=T)


def loop_gain_ss(model: Any, K: np.ndarray) -> Any:
    """q-domain loop gain at the plant input, K (zI − A_q)⁻¹ B_q, of the FTC law's u = −K x."""
    import control

    q = model.shift()
    return control.ss(q.A, q.B, np.atleast_2d(K), np.zeros((1, 1)), dt=model.T)


def _design(plant: Any, theorem: str, T: float) -> Any:
    from sbw_design.design.synth import DesignOptions, default_decay, synthesize

    return synthesize(plant, theorem, "repaired", T, DesignOptions(decay=default_decay(T)))


def section_theorem(ctx: Any, theorem: str) -> Section:
    """One theorem: printed form, repaired designs, poles, frequency responses, thesis gains."""
    import matplotlib

    matplotlib.use("Agg")
    import control
    import matplotlib.pyplot as plt

    from sbw_design.design.synth import DesignInfeasible, default_decay, synthesize
    from sbw_design.model.delta import c2delta
    from sbw_design.model.plant import builtin
    from sbw_design.thesis.load import all_reported_gains

    sid = "thm" + theorem.replace(".", "")
    sec = Section(sid, TITLES[theorem])
    where = f"#{sid}"
    plants = ("sbw2",) if ctx.quick else ("sbw2", "sbw6")
    Ts = (0.01, 0.001) if ctx.quick else (0.1, 0.01, 0.001, 1e-4)

    # printed form
    try:
        synthesize(builtin("sbw2"), theorem, "printed", 0.01)
        printed = ("solved", "the printed LMI was solved: no structural infeasibility found")
        proven = False
    except DesignInfeasible as exc:
        printed = ("infeasible", str(exc))
        proven = "infeasible" in str(exc).lower()
    sec.blocks.append(Para(
        f"Printed form at T = 0.01 s on sbw2 (thesis values of the free parameters): "
        f"**{printed[0]}**. Diagnostic: {printed[1]}"))
    sec.results["printed"] = {"outcome": printed[0], "diagnostic": printed[1]}
    sec.checks.append(Check(
        f"printed Theorem {theorem} is proven infeasible with a diagnostic naming the block and "
        "equation", "structural check before any solve (sbw-design synth --form printed)",
        proven and PRINTED_EXPECTED_INFEASIBLE[theorem], where, printed[1][:160]))

    # repaired designs
    rows, res, designs = [], {}, {}
    for pname in plants:
        p = builtin(pname)
        for T in Ts:
            a = default_decay(T)
            key = f"{pname}@{T:g}"
            try:
                d = _design(p, theorem, T)
            except Exception as exc:  # noqa: BLE001 - shown as a failed check
                rows.append((pname, f"{T:g}", _g(a), "-", "FAIL", "-", "-", "-", str(exc)[:120]))
                res[key] = {"holds": False, "error": str(exc)}
                sec.checks.append(Check(f"repaired Theorem {theorem} certified on {pname} at "
                                        f"T = {T:g}", "solve + numpy re-check", False, where,
                                        str(exc)[:160]))
                continue
            c = d.certificate
            m = c2delta(p, T)
            lam = np.linalg.eigvals(error_matrix(theorem, m, d.gains))
            rho_indep = float(np.max(np.abs(1.0 + T * lam)))
            status = ",".join(sorted({s.status for s in d.solver}))
            min_margin = min(c.margins.values()) if c.margins else float("nan")
            norms = "; ".join(f"‖{k}‖={np.linalg.norm(v):.3g}" for k, v in d.gains.items())
            rows.append((pname, f"{T:g}", _g(a), status, "PASS" if c.holds else "FAIL",
                         f"{c.spectral_radius:.6f}", _g(min_margin), _g(d.solve_time), norms))
            res[key] = {"holds": bool(c.holds), "status": status,
                        "spectral_radius": c.spectral_radius,
                        "spectral_radius_independent": rho_indep, "margins": c.margins,
                        "solve_time": d.solve_time,
                        "gains": {k: np.asarray(v).tolist() for k, v in d.gains.items()}}
            designs[key] = (m, d.gains)
            sec.checks.append(Check(
                f"repaired Theorem {theorem} certified on {pname} at T = {T:g}",
                "numpy re-check: LMI eigenvalues at the recovered point and ρ(I + T·A_err) < 1; "
                "ρ recomputed here from np.linalg.eigvals agrees",
                bool(c.holds) and abs(rho_indep - c.spectral_radius) < 1e-9 and rho_indep < 1,
                where, f"ρ = {c.spectral_radius:.6f}, solver status {status}"))
    sec.blocks.append(Para(
        f"Repaired form (ours, docs/lmi.md): a true LMI keeping the thesis's error dynamics "
        f"{ERROR_EQ[theorem]}; decay rate α = min(30, 0.5/T) 1/s, certified as |1 + Tλ|² ≤ "
        "1 − αT for every error eigenvalue λ. The certificate is recomputed in numpy from the "
        "gains alone (lmi/certificate.py), independent of the solver's claim."))
    sec.blocks.append(Table(("plant", "T [s]", "α [1/s]", "solver status", "certificate",
                             "ρ(I+T·A_err)", "min margin", "solve [s]", "gain norms"),
                            tuple(rows), caption=f"Repaired Theorem {theorem} designs"))
    sec.results["repaired"] = res

    # δ-plane poles, sbw2, one panel per T
    sb2 = [(T, designs[f"sbw2@{T:g}"]) for T in Ts if f"sbw2@{T:g}" in designs]
    if sb2:
        fig, axes = plt.subplots(1, len(sb2), figsize=(3.6 * len(sb2), 3.6), squeeze=False)
        circ = np.exp(1j * np.linspace(0, 2 * np.pi, 400))
        for ax, (T, (m, g)) in zip(axes[0], sb2, strict=True):
            lam = np.linalg.eigvals(error_matrix(theorem, m, g))
            ax.plot(((circ - 1) / T).real, ((circ - 1) / T).imag, "k-", lw=0.8)
            ax.plot(lam.real, lam.imag, "rx")
            ax.set_title(f"T = {T:g} s")
            ax.set_xlabel("Re γ [1/s]")
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(alpha=0.3)
        axes[0][0].set_ylabel("Im γ [1/s]")
        fig.suptitle(f"Theorem {theorem}: δ-plane error poles (sbw2) and |1 + Tγ| = 1")
        sec.blocks.append(Figure(ctx.savefig(fig, f"poles_{sid}.png"),
                                 f"δ-plane poles of the repaired Theorem {theorem} error dynamics "
                                 f"{ERROR_EQ[theorem]} on sbw2; stable inside the circle"))

    # frequency responses at T = 0.01 (sbw2)
    if "sbw2@0.01" in designs:
        m, g = designs["sbw2@0.01"]
        w = np.logspace(-1, np.log10(np.pi / m.T), 300)
        est = fault_estimator_ss(theorem, m, g)
        r = control.frequency_response(est, w)
        mag = np.abs(np.asarray(r.complex).ravel())
        dc = float(np.abs(control.dcgain(est)))
        bw_idx = np.nonzero(mag < mag[0] / np.sqrt(2))[0]
        bw = float(w[bw_idx[0]]) if bw_idx.size else float("nan")
        fr = {"fault_estimator_dc_gain": dc, "fault_estimator_bandwidth_rad_s": bw}
        ncol = 1 if theorem == "5.1" else 2
        fig, axes = plt.subplots(1, ncol, figsize=(5.5 * ncol, 3.6), squeeze=False)
        ax = axes[0][0]
        ax.semilogx(w, 20 * np.log10(mag))
        ax.set_title("fault estimator f → f̂")
        ax.set_xlabel("ω [rad/s]")
        ax.set_ylabel("|f̂/f| [dB]")
        ax.grid(True, which="both", alpha=0.3)
        if theorem != "5.1":
            lg = loop_gain_ss(m, g["K"])
            _, pm, _, _, wgc, _ = control.stability_margins(lg, returnall=False)
            Lw = np.asarray(control.frequency_response(lg, w).complex).ravel()
            ms = float(np.max(np.abs(1.0 / (1.0 + Lw))))
            ax = axes[0][1]
            ax.semilogx(w, 20 * np.log10(np.abs(Lw)))
            ax.axhline(0, color="k", lw=0.6)
            ax.set_title("loop gain K(zI − A_q)⁻¹B_q")
            ax.set_xlabel("ω [rad/s]")
            ax.grid(True, which="both", alpha=0.3)
            fr.update({"loop_sensitivity_peak": ms, "loop_phase_margin_deg": float(pm),
                       "loop_crossover_rad_s": float(wgc)})
        sec.blocks.append(Figure(ctx.savefig(fig, f"freq_{sid}.png"),
                                 "Frequency responses of the designed loops at T = 0.01 s "
                                 "(python-control, discrete time up to the Nyquist frequency)"))
        sec.blocks.append(Para(
            f"Fault estimator: DC gain |f̂/f| = {dc:.4g}, −3 dB bandwidth {bw:.3g} rad/s"
            + ("" if theorem == "5.1" else
               f"; state-feedback loop: sensitivity peak M_s = {fr['loop_sensitivity_peak']:.3g}, "
               f"phase margin "
               f"{fr['loop_phase_margin_deg']:.3g}°, crossover {fr['loop_crossover_rad_s']:.3g} "
               "rad/s")
            + (". With θ < 0 the Theorem 5.1 estimator is biased at DC (δf̂ = θf̂ − Γe has a "
               "leak), as the thesis's structure implies." if theorem == "5.1" else ".")))
        sec.results["frequency_response_T0.01"] = fr
        if theorem != "5.1":
            sec.checks.append(Check(
                f"Theorem {theorem} fault estimator is unbiased for a constant fault",
                "DC gain of f → f̂ (python-control dcgain) = 1", abs(dc - 1) < 1e-6, where,
                f"DC gain {dc:.6g}"))

    # the thesis's reported gains
    rep_rows = []
    for rg in (r for r in all_reported_gains() if r.theorem == theorem):
        pname = "sbw2" if rg.n_states == 2 else "sbw6"
        p = builtin(pname)
        m = c2delta(p, rg.T)
        lam = np.linalg.eigvals(error_matrix(theorem, m, rg.gains))
        rho = float(np.max(np.abs(1 + rg.T * lam)))
        own = pname == "sbw2"
        rep_rows.append((f"{rg.T:g}", pname, f"{rho:.4f}", "yes" if rho < 1 else "no",
                         "thesis plant (3-10)" if own else
                         "our sbw6, not the thesis's unpublished 6-state plant: not evidence "
                         "about the thesis's design"))
        sec.results.setdefault("thesis_gains", []).append(
            {"T": rg.T, "plant": pname, "spectral_radius": rho, "delta_stable": rho < 1})
        if own:
            sec.checks.append(Check(
                f"the thesis's reported Theorem {theorem} gains (T = {rg.T:g}) are checked by "
                "verify on the thesis plant and rejected (not δ-stable)",
                "ρ(I + T·A_err) from the thesis gains", rho >= 1, where, f"ρ = {rho:.4f}"))
    if rep_rows:
        sec.blocks.append(Table(("T [s]", "plant", "ρ(I+T·A_err)", "δ-stable", "meaning"),
                                tuple(rep_rows),
                                caption=f"The thesis's reported Theorem {theorem} gains under "
                                        "our certificate"))
    return sec


def section_theorem51(ctx: Any) -> Section:
    """Theorem 5.1: printed and repaired observer designs."""
    return section_theorem(ctx, "5.1")


def section_theorem52(ctx: Any) -> Section:
    """Theorem 5.2: printed and repaired observer + FTC designs."""
    return section_theorem(ctx, "5.2")


def section_theorem53(ctx: Any) -> Section:
    """Theorem 5.3: printed and repaired non-fragile designs."""
    return section_theorem(ctx, "5.3")
