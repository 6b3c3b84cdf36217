"""Every thesis inconsistency the spec notes list, and what the toolbox does about it.

:data:`ERRATA` is a tuple of :class:`Erratum`; :func:`errata_markdown` renders it as the text of
``docs/errata.md`` (regenerate with ``python -m sbw_design.thesis.errata docs/errata.md``;
a test checks
the committed file equals the output, so the doc cannot go stale).

Sources: the [ERR] / [thesis-bug] markers and the structural findings of
``../shared/spec/{ch2-3,ch4,ch5-thm51,ch5-thm52,ch5-thm53}.md``; thesis line numbers in
``evidence`` refer to ``../shared/thesis/thesis.txt``. ``our_handling`` states the handling the
issues (#3 LMI, #4 MPC/QP, #5 simulation, #6 word length, #8 report) ask for; it describes intent,
not results: whether an implementation achieves it is for the verification report to show.

Severity:

* ``blocking``: the method cannot be used as printed (infeasible, singular, undefined);
* ``major``: a wrong equation or claim that changes results if copied;
* ``minor``: a typo whose correction is unambiguous;
* ``ambiguous``: the text admits several readings; the toolbox picks one and documents it;
* ``claim``: a statement in the text contradicted by the thesis's own data or by analysis.
"""

from __future__ import annotations

import sys
from collections import Counter
from dataclasses import dataclass

__all__ = ["Erratum", "ERRATA", "SEVERITIES", "CHAPTERS", "erratum", "errata_markdown", "main"]

SEVERITIES: tuple[str, ...] = ("blocking", "major", "minor", "ambiguous", "claim")
CHAPTERS: tuple[str, ...] = ("2-3", "4", "5.3", "5.4", "5.5", "5")


@dataclass(frozen=True)
class Erratum:
    """One thesis inconsistency: where, what, the evidence, and the toolbox's handling."""

    id: str
    chapter: str
    equation: str
    summary: str
    evidence: str
    our_handling: str
    severity: str


# Handling phrases shared by several entries (issue numbers refer to `issues show N`).
_PRINTED_LMI = ("lmi/theorem5{n}.py `printed` form runs a structural check before any solve and "
                "raises InfeasibleByConstruction naming the block and equation; `sbw-design synth "
                "--form printed` exits 3 with that message and writes no file (issue 3).")
_REPAIRED_52 = ("`repaired` form (issue 3): w treated as exogenous, K from a δ-domain "
                "state-feedback LMI first (C1, Y = KX), then the augmented observer [e_e; e_f] "
                "with a full Lyapunov matrix P_o (C2), optionally a joint bounded-real LMI (C3); "
                "spec ch5-thm52.md §3.6.")
_REPAIRED_53 = ("`repaired` form T5.3-R (issue 3, spec ch5-thm53.md §3.6): K first, then a joint "
                "δ-domain bounded-real certificate with P = diag(P1, P_o), P_o full, −γ²I on the "
                "disturbance, Lemma 5.4 term for ΔK/ΔL/ΔH over an ε grid; δ-stability post-check "
                "nominal and over sampled F_i.")
_QP = ("mpc_qp builds the condensed QP (H, F, A_in, b) and solves it with Clarabel / OSQP / DAQP "
       "or the embedded fixed-iteration method (issue 4); the thesis closed form is not used as "
       "a solver.")
_DOC = "Recorded here and in docs/assumptions.md; no code depends on it."
_REF = "Kept as reference data in sbw_design.thesis.tables with the flag; the report prints it."


def _e(id_: str, chapter: str, equation: str, summary: str, evidence: str, handling: str,
       severity: str) -> Erratum:
    return Erratum(id_, chapter, equation, summary, evidence, handling, severity)


ERRATA: tuple[Erratum, ...] = (
    # ================================================================ Chapters 2-3
    _e("E3-01", "2-3", "Table 2-1",
       "Table 2-1 (full SbW model parameters) gives symbols and units only, no values; the full "
       "model is never written out or used; unit anomalies ('henry' for rack damping, 'Nm' for "
       "rack mass, 'kgm2' for rack linkage stiffness).",
       "spec ch2-3.md §0 item 1, §2 Table 2-1; thesis lines 441-520.",
       "sbw6 is our own documented model (sbw_design/plant.py SBW6_PARAMS), not the thesis's; "
       "see docs/assumptions.md.", "minor"),
    _e("E3-02", "2-3", "Fig 3-31, (3-10)",
       "Figure 3-31's summing junction prints '+ +' for τ_a, conflicting with the sign of τ_a in "
       "(3-10) (J δ̈ + b δ̇ + τ_f + τ_a = H u).",
       "spec ch2-3.md §1.3 (Figure 3-31).",
       "Plants follow (3-10): load torque enters with a minus sign (Plant.Bt = [−1/J, 0]ᵀ).",
       "minor"),
    _e("E3-03", "2-3", "§3.6 chirp",
       "The identification chirp is '0 to 5 Hz (32 rad/sec)'; 5 Hz is 31.4 rad/s.",
       "spec ch2-3.md §1.3 (Excitation).", _DOC, "minor"),
    _e("E3-04", "2-3", "(3-4)-(3-7)",
       "The closed-loop identification gain K is not printed; J = 2.55, b = 12.80 and "
       "(ω_r, M_r) = (5.1 rad/s, 2.49 dB) agree only to ~3 % (ξ = 0.412 from M_r vs 0.400 "
       "from J, b with K·H = 100.4).",
       "spec ch2-3.md §1.3 consistency check [derived].",
       "The printed J and b are used (sbw2); the mismatch is documented.", "minor"),
    _e("E3-05", "2-3", "(3-8)",
       "Coulomb friction constant F_c = 2.8 is printed without a unit.",
       "spec ch2-3.md §1.3 (3-8); thesis lines 1971-1978.",
       "Taken as N·m at the road wheel (plant.py SBW2_PARAMS); see docs/assumptions.md.",
       "ambiguous"),
    _e("E3-06", "2-3", "Table 2-2",
       "Table 2-2 has a 3-DOF row that the text does not list; the 7-DOF and 8-DOF rows print "
       "'vertical motion' where yaw motion is probably meant; reference numbers [47]-[56] "
       "collide with other uses.", "spec ch2-3.md §2 Table 2-2.", _DOC, "minor"),
    _e("E3-07", "2-3", "§4.2, Table 3-2",
       "§4.2 cites 'Section 3.2' for the plant model, which is in §3.6; the body text calls "
       "Table 3-2 'Table 3.1'.", "spec ch4.md header; spec ch2-3.md §2 Table 3-2.", _DOC,
       "minor"),
    # ================================================================ Chapter 4
    _e("E4-01", "4", "(4-38)-(4-41)",
       "G̃ = G⃖ − G⃗Γ has the wrong sign (should be G⃖ + G⃗Γ), and the partition sizes overlap "
       "by one column (Γ printed (Np − Nc + 1)×Nc).",
       "spec ch4.md §3.3, §7 item 1: the held input adds the tail columns, it cannot subtract "
       "them.",
       "mpc_qp builds the blocked prediction directly (input held after the horizon) and tests "
       "it against a brute-force simulation (issue 4).", "major"),
    _e("E4-02", "4", "(4-48)-(4-50)",
       "The fault-tolerant Ω̃ = Ω⃖ − Ω⃗Γ repeats the sign error; a leftover '2Ḡᵀ Q d̂' term "
       "should be 2Ω̃ᵀ Q d̂.", "spec ch4.md §3.6.",
       "Rebuild the condensed QP with B → B(1 + γ̂) (issue 4).", "major"),
    _e("E4-03", "4", "(4-28)-(4-29)",
       "W is printed starting at C; for predictions y(k+1…k+Np) it must start at CA.",
       "spec ch4.md §3.1, §7 item 2.", "The q-MPC builder uses W = [CA; …; CA^Np] (issue 4).",
       "minor"),
    _e("E4-04", "4", "(4-42)",
       "The Lagrange closed form treats every inequality as an equality: M stacks ± pairs "
       "(4Nc rows of rank ≤ Nc), so M D H⁻¹ (MD)ᵀ is singular and cannot be inverted; also a "
       "missing ½, 'D e_u' for Dᵀe_u, and λ used both as weight and multiplier.",
       "spec ch4.md §3.5, §7 item 3.", _QP, "blocking"),
    _e("E4-05", "4", "(4-32)-(4-36)",
       "The output constraint |δ_f| ≤ 45π/180 is listed in §4.3.4.1 but M has no "
       "output-constraint rows.", "spec ch4.md §3.4, §7 item 4.",
       "Output rows are an option of the QP builder, off by default (issue 4).", "minor"),
    _e("E4-06", "4", "(4-33)",
       "The Δu rows print 'Δu ≤ −Δ𝒰_min' and 'Δu ≤ −Δ𝒰_max' (sign typos); read −Δu ≤ "
       "−Δ𝒰_min and Δu ≤ Δ𝒰_max.", "spec ch4.md §3.4, §7 item 4b.",
       "Box constraints |Δu| ≤ Δu_max built from their meaning (issue 4).", "minor"),
    _e("E4-07", "4", "(4-19), (4-20)",
       "ATSKF: (4-20) lacks Aᵀ in A P̄x Aᵀ and writes ρ for σ; (4-19) uses σ(k) where "
       "σ(k+1|k) is meant.", "spec ch4.md §2 (printed vs cleaned), §7 item 5.",
       "Chapter 4's filter is not part of the toolbox issues; the cleaned equations are kept in "
       "the spec.", "minor"),
    _e("E4-08", "4", "(4-12)-(4-27)",
       "ATSKF incomplete: no P̄x measurement update, residual r̃ and S̃ undefined, (4-15) mixes "
       "the forgetting-factor and Q_γ forms, (4-18) conditions garbled.",
       "spec ch4.md §2 (Missing from the thesis), §7 item 5.",
       "Not implemented by the toolbox; the standard two-stage form is recorded in the spec.",
       "ambiguous"),
    _e("E4-09", "4", "(4-43)-(4-45)",
       "Hypothesis test: numerator index k where j is meant; window L and threshold ε are not "
       "given ('L … equal to the simulation time').", "spec ch4.md §2 (Hypothesis test).",
       "Detection threshold is an assumption (docs/assumptions.md).", "ambiguous"),
    _e("E4-10", "4", "(4-58)-(4-60)",
       "u_eq is said to solve Δs = s(k+1) − s(k) = 0, but the derivation sets s(k+1) = 0.",
       "spec ch4.md §4.2, §7 item 7.", _DOC, "ambiguous"),
    _e("E4-11", "4", "(4-63)",
       "V has constant eigenvalues 0 and 1, so the stated requirement 'eig(U), eig(V) inside "
       "the unit circle' can never hold for V; the closed form of U has a sign error (should be "
       "+ (G/Ω) B(CB)⁻¹C).",
       "spec ch4.md §1.9 (eig(V) = {0, 1} computed), §4.3, §7 item 7.", _DOC, "major"),
    _e("E4-12", "4", "(4-93)",
       "The SMPC penalty −δ Σ min(0, h_j) penalises feasible points under the h ≤ 0 convention; "
       "the penalty exponent δ1 = δ2 = '10q' is unreadable.",
       "spec ch4.md §4.6, §7 item 8.", _DOC, "major"),
    _e("E4-13", "4", "§4.4.3, Table 4-4",
       "'CPSO' names chaotic PSO (§4.4.3), comprehensive-learning PSO (Case I) and clonal PSO "
       "(§4.5); Table 4-4 reports D = 20 / 30 although 'the dimension was 4'; no EPSO row.",
       "spec ch4.md §4.7, §5.3, §7 item 9.", _REF, "minor"),
    _e("E4-14", "4", "§4.3.4.1",
       "Driver torque amplitudes 0.6 / 2 / 2.5 sin t N·m in the setup list, 6 / 16 / 22 sin t "
       "N·m in every figure and table.", "spec ch4.md §3.7, §7 item 10; thesis lines 2694-2709.",
       "Table values taken as authoritative (thesis_data.TABLES 4-1…4-3 rows).", "ambiguous"),
    _e("E4-15", "4", "Case II F(t)",
       "F(t) = 1 − 0.5·sin(4π) on 10 ≤ t ≤ 14 is a constant (sin 4π = 0); the likely intent "
       "1 − 0.5 sin(4πt) gives F > 1 half the time.",
       "spec ch4.md §5.3, §7 item 11; thesis lines 3924-3930.",
       "Kept as printed with the flag (thesis_data.FAULTS caseII).", "ambiguous"),
    _e("E4-16", "4", "§4.3-4.5 text",
       "Section numbering and captions: intro cites §4.3.5/4.3.6 (real: 4.3.4/4.3.5), stray "
       "'5.3.4' and '5.4.3.3 CPSO' headings, the experiment text says 'SMC' for MPC, Fig 4-10 "
       "caption 'MPC vs MPC-PSO', Case II text '5% and 10%' vs 5/15/25 %, 'input concentration "
       "of A, B and C'.", "spec ch4.md §7 item 12.", _DOC, "minor"),
    _e("E4-17", "4", "§4.3.4",
       "§4.3 gives no sampling time, horizons, weights, duration or ATSKF tuning.",
       "spec ch4.md §3.7 (Not given), §7 item 13.",
       "Assumed values documented in docs/assumptions.md.", "ambiguous"),
    _e("E4-18", "4", "Table 4-3",
       "Text claims FDI steering performance 'between 77.60% and 83.95%' and conventional MPC "
       "'less than 30%'; the table shows 73.69-86.58 % and up to 37.88 %.",
       "spec ch4.md §6 Table 4-3.", _REF, "claim"),
    _e("E4-19", "4", "Tables 4-1…4-3",
       "Every 'SD' is about MAE² (0.132² = 0.0174 vs 0.017), not MAE-sized as an SD of a smooth "
       "error would be: probably variance / mean-square error.",
       "spec ch4.md §6 (Observation on SD).",
       "Metrics report SD, variance and MSE so a reader can see which one matches (issue 5).",
       "ambiguous"),
    _e("E4-20", "4", "Tables 4-2, 4-3",
       "Cells '9.35e4' and '4.72e4' have lost the exponent sign (read 9.35e-4, 4.72e-4).",
       "spec ch4.md §6 Tables 4-2, 4-3.",
       "thesis_data keeps the printed text and the reading, flagged uncertain.", "minor"),
    _e("E4-21", "4", "Table 4-5",
       "Np = 20, Nc = 4 is selected as best, though Nc = 6 has lower MAE and SD and Nc = 10 the "
       "lowest SD; the text cites Table 4-5 for the particle sweep (it is Table 4-6).",
       "spec ch4.md §6 Tables 4-5, 4-6.", _REF, "claim"),
    _e("E4-22", "4", "§4.3.5",
       "Experiment reference printed 'δ_f = 0.3 sin(π/4)' (a constant); 0.3 sin(πt/4) is meant.",
       "spec ch4.md §5.2.", _REF, "minor"),
    _e("E4-23", "4", "Algorithm 4.1",
       "Algorithm 4.1 ('SMPC-CSPO' sic) stops at step 4: no update loop, iteration count or "
       "stopping rule; position 'updated by (4-92)' (probably (4-90)).",
       "spec ch4.md §4.7.", _DOC, "ambiguous"),
    # ================================================================ §5.3, Theorem 5.1
    _e("E5.3-01", "5.3", "(5-5) Σ(5,5)",
       "The e_f diagonal block has every sign flipped relative to the proof: printed −2θ − Tθ² − "
       "ε1 − ε2T²θ² − TEᵀHE, derived +(2θ + Tθ² + ε1 + ε2T²θ²) + TEᵀHE. As printed it needs "
       "θ > 0 (an unstable fault model).",
       "spec ch5-thm51.md §2.6 table; (5-13) is printed correctly.",
       "lmi.theorem51 `printed` reproduces it for the record; `repaired` (form R / R2) uses the "
       "(5-13) sign (issue 3).", "major"),
    _e("E5.3-02", "5.3", "(5-5) Σ(1,5)",
       "Σ(1,5) lacks the T·E_δᵀ H A_δ term and the sign of T·E_δᵀ H̃ C_δ is wrong.",
       "spec ch5-thm51.md §2.6 (correct: [HE + (1+Tθ)CᵀΓᵀ + T(HA_δ − H̃C)ᵀE]ᵀ).",
       "Repaired form uses the derived block (issue 3).", "major"),
    _e("E5.3-03", "5.3", "(5-5) Σ(1,1), Σ(1,2)",
       "Σ(1,1) prints A_δH for HA_δ (the block is not even symmetric); the (1,2) transpose is "
       "missing.", "spec ch5-thm51.md §2.6.",
       "lmi.core refuses non-symmetric block matrices; repaired form uses HA_δ (issue 3).",
       "minor"),
    _e("E5.3-04", "5.3", "(5-5) block (3,3)",
       "Block (3,3) = −1/[T(1 + Tε3)] is undefined at the thesis's own point T = 0.01, "
       "ε3 = −100 (1 + Tε3 = 0); at T = 0.1 it is +1.111 > 0, so the printed LMI is infeasible "
       "on inspection.",
       "spec ch5-thm51.md §2.6 (Problems at the thesis's operating point), §3.2 table.",
       _PRINTED_LMI.format(n=1), "blocking"),
    _e("E5.3-05", "5.3", "Theorem 5.1, Lemma 5.2",
       "ε3 = −100 violates Lemma 5.2 (needs ε > 0), and ε3 is missing from the theorem's list of "
       "conditions. With ε3 < 0 the faithful LMI is unsound: at T = 0.1 it accepts gains whose "
       "error dynamics have max|1 + Tλ| up to 758.",
       "spec ch5-thm51.md §0 item 2, §3.2, §3.3 sweep.",
       "Repaired form refuses ε3 ≤ 0 unless explicitly allowed; every returned gain is "
       "post-verified for δ-stability (issue 3).", "major"),
    _e("E5.3-06", "5.3", "(5-3)",
       "Γ_δ is declared 'Γ_δ = Γ_δᵀ > 0' but the reported value is Γ_δ = −24.0108.",
       "spec ch5-thm51.md §2.2; thesis line 5068.",
       "No sign constraint on Γ in the repaired forms; the sign convention of (5-3) is the "
       "contract for gain files (issue 3).", "minor"),
    _e("E5.3-07", "5.3", "(5-3)",
       "θ is 'a constant which will be defined later' and is never defined; the simulation uses "
       "θ = −1.1.", "spec ch5-thm51.md §2.2; thesis line 5065.",
       "θ is an input of the design (default −1.1, the thesis value).", "minor"),
    _e("E5.3-08", "5.3", "(5-4)",
       "The e_f error equation double-counts θ (δe_f = [δf − θf̂] + θe_f + ΓCe_x); the correct "
       "form is δe_f = θe_f + ΓCe_x + φ with φ = δf − θf. The proof's claim that δf − θf̂ is "
       "bounded 'because f is bounded' is circular.", "spec ch5-thm51.md §2.3.",
       "The certificate uses the corrected augmented error matrix A_err = [[A_δ − LC, E_δ], "
       "[ΓC, θI]] (issue 3).", "major"),
    _e("E5.3-09", "5.3", "(5-8), (5-9)",
       "(5-8) is printed as a verbatim copy of (5-7); (5-9) writes the Young bound in the wrong "
       "order (…ε3T²CᵀΓᵀΓC e_xᵀe_x).", "spec ch5-thm51.md §2.4.", _DOC, "minor"),
    _e("E5.3-10", "5.3", "(5-10)",
       "In δV, 'T e_xᵀCᵀΓᵀ e_x' should be T e_xᵀCᵀΓᵀΓC e_x, and the T e_xᵀ(A_δ − LC)ᵀHE e_f "
       "term needs 2T ((5-13) has it right).",
       "spec ch5-thm51.md §2.4 (δV re-derived, checked to 1e-13).", _DOC, "minor"),
    _e("E5.3-11", "5.3", "Theorem 5.1, (5-11)",
       "The theorem claims asymptotic stability; the proof gives only uniform ultimate "
       "boundedness (δV ≤ −αV + γ). (5-11)'s 'δV ≤ ξᵀΣ1ξ + γ < 0' does not follow.",
       "spec ch5-thm51.md §2.4, §2.5.",
       "Repaired form R states its guarantee as δV ≤ −αV + c·sup‖δf − θf‖² (issue 3).",
       "major"),
    _e("E5.3-12", "5.3", "(5-5) block (4,4)",
       "A decoupled block −T at position (4,4) has no counterpart in the proof (spurious, "
       "harmless since −T < 0).", "spec ch5-thm51.md §2.6.",
       "Removed in the repaired form (issue 3).", "minor"),
    _e("E5.3-13", "5.3", "(5-6), Theorem 5.1",
       "Structural limit: with V = e_xᵀHe_x + e_fᵀe_f (fixed weight on e_f) the certified decay "
       "is capped near 2|θ| and the certified gain from φ to e_f is ≥ 1/√(2|θ| − 1) = 0.9129 "
       "for every L and Γ; with θ < 0 a constant fault's estimate is biased (f̂_ss/f ≈ "
       "0.30-0.60).", "spec ch5-thm51.md §0 item 3, §4.1 (γ = 0.9129 computed).",
       "Repaired form R2 uses a full Lyapunov matrix P_o; a bias report f̂_ss/f = κ/(κ + θ) "
       "accompanies every design (issue 3, spec ch5-thm51.md §7).", "major"),
    _e("E5.3-14", "5.3", "(5-19)",
       "'The MPC is based on the state-space model of (5-4)' means (5-2).",
       "spec ch5-thm51.md §5.1.", _DOC, "minor"),
    _e("E5.3-15", "5.3", "(5-21), (5-107)",
       "The Kronecker factor of Γ_N is printed I_{N_y} ∈ ℝ^{N_y×N_y}; it should be ⊗ I_p.",
       "spec ch5-thm51.md §5.1 (5-21); ch5-thm53.md §2.2.",
       "Builders use ⊗ I_p (no effect for the SISO SbW) (issue 4).", "minor"),
    _e("E5.3-16", "5.3", "(5-22)-(5-24)",
       "Off by one: Γ_{N_u}, γ_u and u_y imply N_u + 1 free δ-derivatives (samples u(t_k) … "
       "u(t_{k+N_u})), but Δ𝒰 and the constraint lists stop at t_{k+N_u−1}.",
       "spec ch5-thm51.md §5.1 (5-22), (5-23).",
       "N_u + 1 decision entries, all N_u + 1 samples and moves constrained (issue 4 "
       "conventions).", "ambiguous"),
    _e("E5.3-17", "5.3", "(5-25)",
       "'[u(t_k) ⋯]ᵀ = D⁻¹(𝒰 − e_u)' should be D⁻¹(Δ𝒰 − e_u).", "spec ch5-thm51.md §5.1.",
       "Constraint rows built from the corrected relation (issue 4).", "minor"),
    _e("E5.3-18", "5.3", "(5-26)",
       "The first line of the cost has ΔUᵀΔU without λ (second line has λ); Γ_y is not defined "
       "in §5.3 (§5.4 line 5625 defines Γ_y = Γ_{N_y}ᵀΓ_{N_y}).", "spec ch5-thm51.md §5.1.",
       "Cost Σ(y − r)² + λΣΔu² on samples (Γ_y = Γ_{N_y}ᵀΓ_{N_y}); Γ_y = I is an option "
       "documented as not equivalent (issue 4).", "ambiguous"),
    _e("E5.3-19", "5.3", "(5-27)",
       "M2 (= [−I; I]) is printed as a second 'M1'.", "spec ch5-thm51.md §5.1 (5-27).",
       "Constraint matrix built from its meaning (issue 4).", "minor"),
    _e("E5.3-20", "5.3", "(5-29)",
       "Cross references in the Lagrangian paragraph are scrambled ('(5-27) subject to (5-25) … "
       "original cost (5-24)'); λ is both weight and multiplier.", "spec ch5-thm51.md §5.1.",
       _DOC, "minor"),
    _e("E5.3-21", "5.3", "(5-31), (5-116)",
       "Γ̄ is printed γ_u ⊗ I_{N_y−N_u−1}; the intended meaning is 1_{N_y−N_u−1} ⊗ γ_u.",
       "spec ch5-thm51.md §5.1 (5-31); ch5-thm53.md §2.3.",
       "Hold map built as 1 ⊗ γ_u (issue 4).", "minor"),
    _e("E5.3-22", "5.3", "(5-36) / (5-69)",
       "The optimal-solution formula doubles the gradient but not the Hessian (the unconstrained "
       "formula gives 2u*: 0.330458 vs 0.165229 at T = 0.01), drops λ on the e_u term, and "
       "treating all 4(N_u + 1) = 20 constraint rows as equalities requires inverting a 20×20 "
       "matrix of rank 5.", "spec ch5-thm51.md §0 item 5, §5.1 (5-36).", _QP, "blocking"),
    _e("E5.3-23", "5.3", "§5.3.2 complexity",
       "'O(N_y³(n + m)) … grows exponentially': cubic growth is polynomial.",
       "spec ch5-thm51.md §5.1 (5-36).", _DOC, "minor"),
    _e("E5.3-24", "5.3", "Table 5-1",
       "The text says δ is more accurate than q 'at word lengths of 8, 12 and 16 bits', but at "
       "16 bits q is better (0.0230 < 0.0600); the next paragraph says q is 'more accurate … at "
       "longer word length'.", "spec ch5-thm51.md §6.2; thesis lines 5149-5185.",
       "The word-length study reports our numbers as measured beside the thesis's, with the "
       "reading of RMSE used (issues 6, 8).", "claim"),
    _e("E5.3-25", "5.3", "Fig 5-5",
       "Fig 5-5 reports different steering performance for δ-MPC and q-MPC (e.g. 49.30 % for "
       "q at T = 0.001), but with the same cost the two are the same QP in exact arithmetic "
       "(u* agrees to 1e-55 at 60 digits): the gap must come from a different cost, controller "
       "or observer, or rounding; the thesis does not say which.",
       "spec ch5-thm51.md §5.3 (equivalence test), §6.2.",
       "Fig 5-5-style comparison run with identical costs; differences reported with their "
       "cause (issues 4, 5).", "claim"),
    _e("E5.3-26", "5.3", "(5-5) vs q-LMI",
       "The δ and q observer LMIs have the same feasible set (q = T·δ after a congruence); the "
       "δ form helps only numerically, and only with a √T-balanced Schur block; the thesis's "
       "own Schur scaling (T(·)ᵀ, −TH) is as badly conditioned as q (cond ∝ 1/T).",
       "spec ch5-thm51.md §0 item 4, §4.3 table.",
       "Repaired δ LMIs use the balanced √T Schur block; shift versions at T = 1e-4 shown for "
       "the conditioning difference (issue 3).", "claim"),
    # ================================================================ §5.4, Theorem 5.2
    _e("E5.4-01", "5.4", "(5-76)",
       "Theorem 5.2 is infeasible as printed for every T > 0 and every K: the diagonal blocks "
       "Ω(3,3) = T·B_δᵀP2B_δ ⪰ 0 (> 0 when B_δ ≠ 0, P2 ≻ 0) and Ω(4,4) = (T + 2)P4 + TP2 ≻ 0 "
       "cannot be negative. Cause: block-diagonal P with Ã(3,3) = 0, and an unstable w row.",
       "spec ch5-thm52.md §3.5 (solver check: infeasible at T = 0.1, 0.001; SCS "
       "'optimal_inaccurate' with max eig +2.4e-6 at 0.01).",
       _PRINTED_LMI.format(n=2) + " " + _REPAIRED_52, "blocking"),
    _e("E5.4-02", "5.4", "(5-76)",
       "Bilinear, not an LMI: Ω(1,1), Γ(1,1), Γ(5,1) contain X Kᵀ Bᵀ; Y = KX linearises those "
       "but breaks Ω(1,2) = −BK and the T(BK)ᵀ entries. The thesis calls it both a 'matrix "
       "inequality' and an 'LMI'.", "spec ch5-thm52.md §3.4.", _REPAIRED_52, "blocking"),
    _e("E5.4-03", "5.4", "(5-75)",
       "The augmented error system's last block row says δw = w (exponential growth, "
       "w_{k+1} = (1 + T)w_k), so (5-74) is unstable for every K, L, G and T > 0; the (1,4) "
       "block is 0 but should be −I.", "spec ch5-thm52.md §2.4.",
       "w is an exogenous input (B_w = [−I; I; 0]) in the repaired design and the certificate "
       "uses the 3-block error system of issue 3.", "blocking"),
    _e("E5.4-04", "5.4", "(5-40)",
       "Dimensions swapped: 'G ∈ ℝ^{n×p} and L ∈ ℝ^{m×p}'; correct L ∈ ℝ^{n×p}, G ∈ ℝ^{m×p}.",
       "spec ch5-thm52.md §2.1.", "Gain files store L (n×p) and G (m×p) (issue 3).", "minor"),
    _e("E5.4-05", "5.4", "Theorem 5.2 statement",
       "The statement calls e_e the tracking error and e_x the estimation error; the definitions "
       "(line 5883) are the other way round.", "spec ch5-thm52.md §2.2.",
       "The definitions govern: e_x = x − x_f, e_e = x_f − x̂_f.", "minor"),
    _e("E5.4-06", "5.4", "(5-71)",
       "'A_δ − K B_δ' and 'K B_δ' have incompatible dimensions (B_δK meant), and the printed "
       "equation drops −w (nominal model has no w, the faulty plant does).",
       "spec ch5-thm52.md §2.3 (re-derived).",
       "Certificate error matrix uses B_δK (issue 3 A_err for Theorem 5.2).", "major"),
    _e("E5.4-07", "5.4", "Theorem 5.2, §5.4.4(a)",
       "ε1…ε5 are declared but never appear in (5-76); the simulation's 'ε1 = ε2 = 0.1' has no "
       "effect.", "spec ch5-thm52.md §3.1; thesis line 6392.", _REF, "minor"),
    _e("E5.4-08", "5.4", "Theorem 5.2",
       "'X = Xᵀ ≥ 0' must be X ≻ 0, since X = P1⁻¹.", "spec ch5-thm52.md §3.1.",
       "Strict definiteness with an explicit margin above solver tolerance (issue 3).", "minor"),
    _e("E5.4-09", "5.4", "Theorem 5.2 gain recovery",
       "G = (Ḡ P2⁻¹)ᵀ does not fit the dimensions; the proof's Ḡ = GᵀP3 gives G = (Ḡ P3⁻¹)ᵀ. "
       "The trailing P2 / P3 in Ω(2,3), Γ(7,2), Γ(8,2) are typos (would make the matrix "
       "bilinear and dimensionally inconsistent).", "spec ch5-thm52.md §3.1, §3.4.",
       "Recovery with P3; variables L̄ = LᵀP2, Ḡ = GᵀP3 (issue 3).", "minor"),
    _e("E5.4-10", "5.4", "(5-77)-(5-84)",
       "The proof says P = diag(P1, P2, P3) but then uses a 4-block P = diag(P1, P2, P3, P4).",
       "spec ch5-thm52.md §3.1.", _DOC, "minor"),
    _e("E5.4-11", "5.4", "Υ(2,4), Ω(2,4)",
       "Expanding Υ gives P2 + T·A_LᵀP2; the T is missing in Υ(2,4) and Ω(2,4).",
       "spec ch5-thm52.md §3.3 (every other printed Υ block checked numerically).",
       "`printed` form offers τ24 = 1 (as printed) or T (issue 3).", "minor"),
    _e("E5.4-12", "5.4", "Ω(2,2)",
       "Transposes lost: printed P2A_δ − L̄C_δ + A_δᵀP2 − C_δᵀL̄ (should be −L̄ᵀC − CᵀL̄).",
       "spec ch5-thm52.md §3.4.", "Symmetric form used (issue 3).", "minor"),
    _e("E5.4-13", "5.4", "(5-37)-(5-40), (5-42)-(5-69)",
       "τ_a enters through B_δ (the input matrix of u, a unit mismatch: τ_a is a torque in N·m, "
       "u a voltage), whereas (4-1) has B_τ with −1/J; w is called 'matched' but the simulated "
       "w = 0.05 A_δ x_f is not in range(B_δ).",
       "spec ch5-thm52.md §1.4.",
       "The measured τ_a enters through the plant's load-torque input Bt (−1/J) in the plant, "
       "the observer, the nominal model and the MPC prediction (sbw_design/controller.py, "
       "docs/mpc.md; issues 4, 5).", "ambiguous"),
    _e("E5.4-14", "5.4", "§5.4.4(f)",
       "'three designed fault scenarios' but five are listed.",
       "spec ch5-thm52.md §4.1; thesis lines 6405-6446.", _REF, "minor"),
    _e("E5.4-15", "5.4", "§5.4.4 f4, f5",
       "f5 is printed 't = 1,2,3,4,5,6,7,7 s' (sic); f4 'for t = 3' and f5 can be one-sample "
       "pulses or steps.", "spec ch5-thm52.md §4.2.",
       "Pulse vs step configurable, one-sample pulses by default (issue 5); see "
       "docs/assumptions.md.", "ambiguous"),
    _e("E5.4-16", "5.4", "(5-63), Algorithm 5.2",
       "Stale cross-references: the optimal solution is cited as '(5-63)' (it is (5-69)); "
       "Algorithm 5.2 cites '(5-36)' and '(5-43)'; its step 5 calls G the 'state feedback gain' "
       "(K is meant).", "spec ch5-thm52.md §2.5 (Text anomalies).", _DOC, "minor"),
    _e("E5.4-17", "5.4", "(5-69)",
       "Closed form again treats every constraint row as an equality (not a valid QP solution); "
       "factors 2 / ½ and signs partly garbled.", "spec ch5-thm52.md §2.5.", _QP, "blocking"),
    _e("E5.4-18", "5.4", "Table 5-2",
       "Neither row is monotone in word length (δ: 12-bit 0.0234 < 16-bit 0.0255; q: 4-bit "
       "0.233 < 8-bit 0.262), and the protocol (what was quantised, scaling, rounding, which "
       "RMSE) is not given.", "spec ch5-thm52.md §5.1-5.3.",
       "Both RMSE readings (rmse_vs_float, rmse_tracking) reported; protocol choices "
       "documented, not tuned toward the thesis (issue 6).", "ambiguous"),
    _e("E5.4-19", "5.4", "Fig 5-14, Table 5-2",
       "The fault used in Fig 5-14 and in the Table 5-2 word-length run is not stated.",
       "spec ch5-thm52.md §4.4, §5.3.", "Scenario documented by the word-length study (issue 6).",
       "ambiguous"),
    # ================================================================ §5.5, Theorem 5.3
    _e("E5.5-01", "5.5", "(5-96) Σ(1,1) slot 3",
       "Theorem 5.3 is infeasible as printed: the fault-error diagonal (slot 3, Σ(1,1) position "
       "(3,3)) is exactly 0; worse, (TĀᵀPĀ)₃₃ = T·B_δᵀ(P1 + P2)B_δ ≻ 0, so δV > 0 along "
       "(0, 0, e_f) for every block-diagonal P and T > 0.",
       "spec ch5-thm53.md §0 item 2(a), §3.5 F1.",
       _PRINTED_LMI.format(n=3) + " " + _REPAIRED_53, "blocking"),
    _e("E5.5-02", "5.5", "(5-96) Σ(5,5) slot 16",
       "The disturbance diagonal is +T·G_δᵀP2G_δ ⪰ 0: requiring δV < 0 for every disturbance, "
       "including x̃ = 0, d ≠ 0, is impossible (needs a −γ²I / ISS term).",
       "spec ch5-thm53.md §0 item 2(b), §3.5 F2.",
       _PRINTED_LMI.format(n=3) + " Repaired form adds −γ²I and minimises γ².", "blocking"),
    _e("E5.5-03", "5.5", "(5-96)",
       "Bilinear, not an LMI: Ω(1,1) contains B_δKX, Π·XM1ᵀM1X is quadratic in X, and blocks "
       "like (1/ε_i)P2E2 multiply scalar and matrix variables; an LMI only for fixed K and "
       "fixed ε1…ε4.", "spec ch5-thm53.md §0 item 3, §3.5 F5.", _REPAIRED_53, "blocking"),
    _e("E5.5-04", "5.5", "Theorem 5.3 gain recovery",
       "H = (H̃ P2⁻¹)ᵀ should read H = (H̃ P3⁻¹)ᵀ (the proof ends with H̃ = HᵀP3); X ≥ 0 must "
       "be X ≻ 0; the proof ends 'the LMI (5-96) of Theorem 5.2 is obtained' (5.3 meant).",
       "spec ch5-thm53.md §3.1.", "Recovery with P3, strict X (issue 3).", "minor"),
    _e("E5.5-05", "5.5", "(5-87)",
       "Dimensions swapped: 'H ∈ ℝ^{n×p}, L ∈ ℝ^{m×p}'; correct L ∈ ℝ^{n×p}, H ∈ ℝ^{q×p}.",
       "spec ch5-thm53.md §1.4.", "Gain files store L (n×p), H (q×p) (issue 3).", "minor"),
    _e("E5.5-06", "5.5", "Theorem 5.3 statement",
       "The statement swaps the error names ('tracking error e_s, state estimation error e_x').",
       "spec ch5-thm53.md §1.6.", "Definitions govern: e_x = x − x_f, e_s = x_f − x̂_f.",
       "minor"),
    _e("E5.5-07", "5.5", "(5-92), (5-93)",
       "(5-92) prints '(K + ΔK)B_δ' (B_δ(K + ΔK) meant); (5-93) omits + G_δw, which is present "
       "in (5-95).", "spec ch5-thm53.md §1.6.",
       "Error system built from (5-95) with B_δK (issue 3 A_err).", "minor"),
    _e("E5.5-08", "5.5", "(5-88), (5-90) vs (5-95)",
       "Index relabelling: (5-88)/(5-90) define ΔL = E1F1M1, ΔH = E2F2M2, ΔK = E3F3M3; (5-95) "
       "and Theorem 5.3 use ΔK = E1F1M1, ΔL = E2F2M2, ΔH = E3F3M3.",
       "spec ch5-thm53.md §1.6 (consistent with Λ(2,2)).",
       "Theorem-5.3 labelling used in code and in the plant TOML [uncertainty] table (issue 3).",
       "minor"),
    _e("E5.5-09", "5.5", "(5-96) Σ(2,2)",
       "Σ(2,2)'s fourth entry −1/ε1 duplicates Σ(3,3) and breaks the 28-slot congruence count; "
       "Σ(2,2) is decoupled (row 2 all zero off the diagonal), so TΔĀᵀPΔĀ is double-counted or "
       "dropped.", "spec ch5-thm53.md §3.3, §3.5 F3-F4.",
       "`printed` form assembles the blocks per the slot map with a printed/derived switch "
       "(issue 3, spec ch5-thm53.md §7.2).", "minor"),
    _e("E5.5-10", "5.5", "(5-102)",
       "The Lemma 5.2 split uses X on both sides (αXαᵀ + βᵀXβ); Lemma 5.2 needs Q and Q⁻¹, so "
       "the step is valid only if P1 = I.", "spec ch5-thm53.md §3.5 F6.",
       "Not used by the repaired form.", "major"),
    _e("E5.5-11", "5.5", "(5-101), Π",
       "Applying Lemma 5.4 with ε4 adds ε4M̃ᵀM̃; Π should be ε1 + ε2 + ε3 + ε4, printed "
       "ε1 + ε2 + ε3.", "spec ch5-thm53.md §3.5 F7.", _DOC, "minor"),
    _e("E5.5-12", "5.5", "(5-96) Σ(1,1), Σ(1,4), Σ(1,7)",
       "Printed sign and transpose errors: Σ12 (B_δK for −B_δK), Σ23, Σ24 (T X(−B_δK)ᵀ, slot 2 "
       "not X-scaled), Σ26, Σ34 (dimensionally wrong for m ≠ n), Γ(1,1)(2,1) (sign of the L̄ "
       "term, missing ᵀ on C_δ); P1/P2 typos in the proof's Ψ(2,1) and Ῡ(2,7).",
       "spec ch5-thm53.md §3.4 tables, §3.5 F8.",
       "`printed` form offers printed vs derived entries (issue 3).", "minor"),
    _e("E5.5-13", "5.5", "(5-129), (5-130)",
       "The printed 'minimax' QCQP minimises jointly over [u; w]: it is the best case, not the "
       "worst case. The true max of a convex cost over the w-box is at a vertex.",
       "spec ch5-thm53.md §0 item 5, §2.4.",
       "mpc_qp.minimax keeps `printed` labelled as best case, and adds `worst_case` (epigraph "
       "over the 2^{Ny+1} box vertices, Clarabel) and a code-generatable `tightened` QP "
       "(issue 4).", "blocking"),
    _e("E5.5-14", "5.5", "(5-127)",
       "A_g and C2 do not follow from (5-126): they treat w as entering with −I and Γ_{N_y} as "
       "the weight, drop ℍ, drop DᵀD and D; ς and Ĝ are undefined in §5.5 (carried over from "
       "§5.4).", "spec ch5-thm53.md §2.4 (5-127).",
       "Quadratic terms derived from (5-126): A_uu, A_uw = G̃ᵀΓ_yℍ, A_ww = ℍᵀΓ_yℍ (issue 4).",
       "major"),
    _e("E5.5-15", "5.5", "(5-126)",
       "The upper disturbance bound is printed 'Γ_{N_y}w ≤ −𝒲_max' ((5-127) corrects it).",
       "spec ch5-thm53.md §2.4.", "Box |w| within [w_min, w_max] (issue 4).", "minor"),
    _e("E5.5-16", "5.5", "(5-126)-(5-130)",
       "𝒰_min/𝒰_max are said to have N_u elements and 𝒲 N_y; the true sizes are N_u + 1 and "
       "N_y + 1 (E has 2N_y + 4N_u + 6 rows).", "spec ch5-thm53.md §2.4.",
       "Sizes N_u + 1 and N_y + 1 (issue 4).", "minor"),
    _e("E5.5-17", "5.5", "§5.5.3 reported gains",
       "The reported Theorem 5.3 gains (L = [0.6469, 0.9184]ᵀ, H = −37.7982, K = [−0.4599, "
       "−0.06633]) do not make the nominal error system (5-95) δ-stable on the thesis's "
       "2-state plant with the printed sign conventions: ρ(I + T(A_δ − B_δK)) = 1.1045, "
       "observer block 1.0915 [derived].", "spec ch5-thm53.md §0 item 4, §4.4.",
       "`sbw-design verify` must reject them on sbw2 at T = 0.01 if the certificate fails; the "
       "result goes into the report (issues 3, 8). A test in tests/test_thesis_data.py "
       "recomputes ρ independently.", "claim"),
    _e("E5.5-18", "5.5", "§5.5.3 scenario 2(b)",
       "The disturbance V(t_k) = 0.05 sin(t)·ones(6,1) has 6 entries while §5.5's plant has "
       "n = 2.", "spec ch5-thm53.md §4.3; thesis line 8375.",
       "Mapping of the disturbance to n = 2 is an assumption (docs/assumptions.md).",
       "ambiguous"),
    _e("E5.5-19", "5.5", "§5.5.3 scenario 2(b), (5-131)",
       "The robustness run is 'with fault f3(t)' (item b) and 'a permanent failure' 0.2 sin(t), "
       "t ≥ 5 (item d, (5-131)).", "spec ch5-thm53.md §4.3; thesis lines 8375-8387.",
       "Fault configurable; (5-131) is thesis_data's default for the robustness run (issue 5).",
       "ambiguous"),
    _e("E5.5-20", "5.5", "Theorem 5.3 proof",
       "'By applying Lemma 5.1' where the Schur complement (Lemma 5.3) is meant.",
       "spec ch5-thm53.md §1.1.", _DOC, "minor"),
    _e("E5.5-21", "5.5", "Fig 5-18",
       "Fig 5-18 is also captioned 'loss of effectiveness' (probably permanent failure).",
       "spec ch5-thm53.md §4.2.", _DOC, "minor"),
    _e("E5.5-22", "5.5", "§5.5.3 A.3",
       "'The desired steering angle is set as … τ_d = 1.6 sin(t) N∙m': an angle with torque "
       "units; f3 is called 'the second fault signal'.",
       "spec ch5-thm53.md §4.1; thesis lines 8294-8310.", _REF, "ambiguous"),
    _e("E5.5-23", "5.5", "Table 5-3",
       "MPC's MAE and SD decrease as the parameter variation grows, and PD's MAE is "
       "non-monotone; only δ-MPC degrades monotonically. 'MPC' is called both 'shift-operator "
       "MPC' and 'nominal MPC'.", "spec ch5-thm53.md §4.3, §5.",
       "Only the ordering δ-MPC < MPC < PD is tested as the reproducible claim (issue 5).",
       "claim"),
    _e("E5.5-24", "5.5", "Lemma 5.4",
       "The hypothesis is printed FᵀF < I; the standard (and needed) form is FᵀF ≤ I.",
       "spec ch5-thm53.md §1.1.", "F_i sampled on the closed unit ball (issue 3).", "minor"),
    # ================================================================ Chapter 5, general
    _e("E5-01", "5", "§5.3, §5.4 reported gains",
       "The reported gains of Theorems 5.1 and 5.2 have 6 entries (L 6×1, K 1×6) and the §5.4 "
       "robustness test injects ones(6,1), but the only model in the thesis is 2-state "
       "(§5.3 says the model is (4-1)); the 6-state model is never given, so those gains cannot "
       "be reproduced or checked.",
       "spec README.md; ch5-thm51.md §2.1; ch5-thm52.md §1.2; thesis lines 5067, 6454-6457, "
       "6561-6562.",
       "sbw6 is our own documented 6-state model with the same 1-input/1-output shape "
       "(plant.py); the thesis gains are kept as unverifiable reference data "
       "(thesis_data.REPORTED_GAINS, verifiable=False).", "blocking"),
    _e("E5-02", "5", "Figs 5-4, 5-5, 5-9, 5-14, 5-21",
       "'Steering performance percentage' is never defined in Chapter 5 (Ch. 4 line 2870: "
       "'proportion of actual front wheel angle to the reference front wheel angle').",
       "spec ch5-thm51.md §6.2; ch5-thm52.md §4.4.",
       "Ch. 4's ratio definition, configurable, RMS by default (issue 5); see "
       "docs/assumptions.md.", "ambiguous"),
    _e("E5-03", "5", "(5-2), (5-85)",
       "The simulations use an '8-DOF vehicle model [52] with Dugoff tyres' whose parameters "
       "are never given; the steering-wheel subsystem turning τ_d into the reference is "
       "unspecified.", "spec ch2-3.md §1.2; ch5-thm52.md §4.1(d).",
       "2-DOF bicycle + Dugoff tyre as the documented default, driver/steering-wheel model "
       "documented (issue 5, see docs/simulation.md).", "ambiguous"),
)


def erratum(id_: str) -> Erratum:
    """The erratum with the given id."""
    for e in ERRATA:
        if e.id == id_:
            return e
    raise KeyError(f"no erratum {id_!r}")


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


_CHAPTER_TITLES = {
    "2-3": "Chapters 2-3: SbW structure and the identified plant",
    "4": "Chapter 4: shift-operator FTC (ATSKF + MPC, SMPC + CPSO)",
    "5.3": "§5.3: Theorem 5.1 and the condensed δ-MPC",
    "5.4": "§5.4: Theorem 5.2, δ-MPC with fault compensation",
    "5.5": "§5.5: Theorem 5.3 and the minimax δ-MPC",
    "5": "Chapter 5, all sections",
}


def errata_markdown(errata: tuple[Erratum, ...] = ERRATA) -> str:
    """The text of ``docs/errata.md``: a summary table, then every erratum in full."""
    sev = Counter(e.severity for e in errata)
    lines = [
        "# Thesis errata",
        "",
        "<!-- Generated by `python -m sbw_design.thesis.errata docs/errata.md` from "
        "sbw_design/errata.py. Do not edit by hand: tests/test_thesis_data.py checks this file "
        "equals the generator's output. -->",
        "",
        f"{len(errata)} inconsistencies of the thesis found by the spec notes "
        "(`../shared/spec/*.md`), with the evidence and what the toolbox does about each. "
        "Thesis line numbers refer to `../shared/thesis/thesis.txt`. *Our handling* states the "
        "intended handling from the project issues; whether an implementation achieves it is "
        "shown by the verification report, not claimed here.",
        "",
        "Severity: **blocking** the method cannot be used as printed; **major** a wrong equation "
        "or claim that changes results; **minor** a typo with an unambiguous fix; **ambiguous** "
        "several readings, one chosen and documented; **claim** a statement contradicted by the "
        "thesis's own data or by analysis.",
        "",
        "| severity | count |",
        "|---|---|",
    ]
    lines += [f"| {s} | {sev.get(s, 0)} |" for s in SEVERITIES]
    lines += ["", "## Summary", "", "| id | chapter | equation | severity | summary |",
              "|---|---|---|---|---|"]
    for e in errata:
        lines.append(f"| [{e.id}](#{e.id.lower().replace('.', '')}) | {e.chapter} | "
                     f"{_cell(e.equation)} | {e.severity} | {_cell(e.summary)} |")
    for ch in CHAPTERS:
        group = [e for e in errata if e.chapter == ch]
        if not group:
            continue
        lines += ["", f"## {_CHAPTER_TITLES[ch]}"]
        for e in group:
            lines += [
                "",
                f"### {e.id}",
                "",
                f"- **Equation:** {e.equation}",
                f"- **Severity:** {e.severity}",
                f"- **Summary:** {e.summary}",
                f"- **Evidence:** {e.evidence}",
                f"- **Our handling:** {e.our_handling}",
            ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """``python -m sbw_design.thesis.errata [PATH]``: write the errata doc (stdout without PATH)."""
    args = sys.argv[1:] if argv is None else argv
    text = errata_markdown()
    if args:
        from codegen.atomic import write_text as atomic_write_text

        atomic_write_text(args[0], text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
