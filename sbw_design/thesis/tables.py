"""The thesis's printed numbers: reference data a verification report puts beside our results.

Everything here is copied from the spec notes (``../shared/spec/*.md``), which decode the PDF
extraction ``../shared/thesis/thesis.txt``; every item carries a ``source`` string naming the
spec file and section and the thesis line numbers. Nothing here is computed by the toolbox and
nothing here is claimed to be reproduced: these are the thesis's values, with the flags the spec
attaches to them (``uncertain``: the reading is a reconstruction, with the reason).

Public names
------------
* :data:`REPORTED_GAINS` -- the gains printed as solutions of Theorems 5.1, 5.2 and 5.3
  (:class:`ReportedGains`); :func:`reported_gains` looks one up by theorem and T.
* :data:`TABLES` -- Tables 4-1 … 4-7 and 5-1 … 5-4 (:class:`ThesisTable`), labels as printed;
  :func:`table` looks one up by id ("5-1").
* :data:`SETTINGS` -- each section's simulation / experiment settings (:class:`SimSettings`);
  :func:`settings` looks one up by key ("5.4").
* :data:`FAULTS` -- every fault scenario by formula as printed (:class:`FaultDef`);
  :func:`faults` filters by section.
* :data:`DISTURBANCES` -- the robustness disturbances and parameter variations
  (:class:`DisturbanceDef`).
* :data:`FIGURE_CLAIMS` -- what the text says each cited figure shows (:class:`FigureClaim`).
* :data:`IDENTIFIED_PLANT` -- the Chapter 3 identification numbers (J, b, H, F_c, ω_r, M_r …).
* :data:`METRICS` -- the error measures as the thesis defines them (:class:`MetricDef`).
* :func:`parse_cell` -- the number a printed table cell holds (float, (lo, hi) range or None).

Units: SI, angles in rad, unless a ``units`` field says otherwise (the thesis often does not
say; then the field says "not printed").
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

__all__ = [
    "Uncertain",
    "ReportedGains",
    "ThesisTable",
    "SimSettings",
    "FaultDef",
    "DisturbanceDef",
    "FigureClaim",
    "MetricDef",
    "REPORTED_GAINS",
    "TABLES",
    "SETTINGS",
    "FAULTS",
    "DISTURBANCES",
    "FIGURE_CLAIMS",
    "IDENTIFIED_PLANT",
    "METRICS",
    "reported_gains",
    "table",
    "settings",
    "faults",
    "parse_cell",
]


def _ro(a: Any, shape: tuple[int, int] | None = None) -> np.ndarray:
    """A read-only 2-D float array (column vectors (n, 1), row gains (1, n))."""
    arr = np.array(a, dtype=float)
    if shape is not None:
        arr = arr.reshape(shape)
    elif arr.ndim == 0:
        arr = arr.reshape(1, 1)
    arr.setflags(write=False)
    return arr


def _frozen_map(d: Mapping[str, Any] | None = None) -> Mapping[str, Any]:
    return MappingProxyType(dict(d or {}))


@dataclass(frozen=True)
class Uncertain:
    """A value whose reading is a reconstruction ([?] in the spec): what, and why."""

    what: str
    reason: str


# ============================================================================================
# Reported gains
# ============================================================================================


@dataclass(frozen=True)
class ReportedGains:
    """Gains printed in the thesis as the solution of one theorem at one sampling period.

    ``gains`` uses the gain-file names (issue 3): ``L``, ``Gamma``, ``theta`` (Thm 5.1);
    ``K``, ``L``, ``G`` (Thm 5.2); ``K``, ``L``, ``H`` (Thm 5.3). L is a column (n, 1), K a
    row (1, n), scalars (1, 1). ``n_states`` is the plant dimension the shapes imply;
    ``design_params`` the printed design constants (ε, θ). ``verifiable`` says whether the
    plant behind the gains is known (False: the 6-state model is never given).
    """

    theorem: str
    section: str
    T: float
    gains: Mapping[str, np.ndarray]
    n_states: int
    n_inputs: int
    n_outputs: int
    design_params: Mapping[str, float]
    verifiable: bool
    note: str
    source: str
    uncertain: tuple[Uncertain, ...] = ()


def _col(v: Sequence[float]) -> np.ndarray:
    return _ro(v, (len(v), 1))


def _row(v: Sequence[float]) -> np.ndarray:
    return _ro(v, (1, len(v)))


_SIGN_FLAG = Uncertain(
    "minus signs printed detached (e.g. '0.1601 − 7.8012')",
    "read as negative entries, as in spec ch5-thm52.md §4.3",
)

REPORTED_GAINS: tuple[ReportedGains, ...] = (
    ReportedGains(
        theorem="5.1", section="5.3", T=0.01,
        gains=_frozen_map({
            "L": _col([-0.0533, 0.4489, 8.1172, -8.0383, -0.4389, -0.9291]),
            "Gamma": _ro(-24.0108),
            "theta": _ro(-1.1),
        }),
        n_states=6, n_inputs=1, n_outputs=1,
        design_params=_frozen_map({"eps1": 0.1, "eps2": 0.1, "eps3": -100.0, "theta": -1.1}),
        verifiable=False,
        note="6-state values, but §5.3 says the model is (4-1), which is 2-state; the 6-state "
             "model is never given. Gamma < 0 contradicts 'Γ_δ = Γ_δᵀ > 0'; eps3 = −100 "
             "violates Lemma 5.2 (ε > 0) and makes 1 + T·eps3 = 0.",
        source="spec ch5-thm51.md §6.1 and §7; thesis lines 5027 (eps1 = eps2 = 0.1), "
               "5064-5068 (T, eps3, theta, L, Gamma)",
    ),
    ReportedGains(
        theorem="5.2", section="5.4", T=0.01,
        gains=_frozen_map({
            "K": _row([-0.4352, 0.1635, 0.1768, -0.1063, -0.4422, -0.0588]),
            "L": _col([0.6735, 0.9345, 0.1601, -7.8012, 0.2187, -0.2274]),
            "G": _ro(-38.0152),
        }),
        n_states=6, n_inputs=1, n_outputs=1,
        design_params=_frozen_map({"eps1": 0.1, "eps2": 0.1}),
        verifiable=False,
        note="6-state values; the model is never given. Theorem 5.2 as printed is infeasible "
             "(Ω(3,3) = T·BᵀP₂B ⪰ 0), so these cannot be genuine solutions of (5-76). The "
             "eps values are printed but appear nowhere in (5-76).",
        source="spec ch5-thm52.md §4.3; thesis lines 6392 (eps), 6454-6457",
        uncertain=(_SIGN_FLAG,),
    ),
    ReportedGains(
        theorem="5.2", section="5.4", T=0.001,
        gains=_frozen_map({
            "K": _row([0.09570, -0.0292, 0.4615, -0.0202, 0.0250, -0.005]),
            "L": _col([-9.5937, 26.3461, 501.0156, 1.9323, -2.2981, -1.2138]),
            "G": _ro(-56.3453),
        }),
        n_states=6, n_inputs=1, n_outputs=1,
        design_params=_frozen_map({"eps1": 0.1, "eps2": 0.1}),
        verifiable=False,
        note="Mixed precision as printed ('0.09570', '−0.005'). Same caveats as T = 0.01.",
        source="spec ch5-thm52.md §4.3; thesis lines 6582-6585",
        uncertain=(_SIGN_FLAG,),
    ),
    ReportedGains(
        theorem="5.2", section="5.4", T=0.1,
        gains=_frozen_map({
            "K": _row([-0.0253, -0.0232, 0.0446, 0.0562, 0.0361, 0.0253]),
            "L": _col([-0.0320, -2.5339, -22.2233, -33.3330, 0.0413, -0.0621]),
            "G": _ro(-5.4430),
        }),
        n_states=6, n_inputs=1, n_outputs=1,
        design_params=_frozen_map({"eps1": 0.1, "eps2": 0.1}),
        verifiable=False,
        note="Same caveats as T = 0.01.",
        source="spec ch5-thm52.md §4.3; thesis lines 6586-6588",
        uncertain=(_SIGN_FLAG,),
    ),
    ReportedGains(
        theorem="5.3", section="5.5", T=0.01,
        gains=_frozen_map({
            "K": _row([-0.4599, -0.06633]),
            "L": _col([0.6469, 0.9184]),
            "H": _ro(-37.7982),
        }),
        n_states=2, n_inputs=1, n_outputs=1,
        design_params=_frozen_map({}),
        verifiable=True,
        note="2-state shapes, consistent with sbw2. The spec's check (ch5-thm53.md §4.4) finds "
             "the nominal error system (5-95) NOT δ-stable on sbw2 with the printed sign "
             "conventions: ρ(I + T(A_δ − B_δK)) = 1.1045, observer block 1.0915. The ε's and "
             "the uncertainty structure (E_i, M_i) used are not printed.",
        source="spec ch5-thm53.md §4.2 and §4.4; thesis lines 8326-8330",
        uncertain=(Uncertain("K printed '[−0.4599 − 0.06633]'",
                             "read as [−0.4599, −0.06633]"),),
    ),
)


def reported_gains(theorem: str, T: float) -> ReportedGains:
    """The gains the thesis reports for ``theorem`` ("5.1", "5.2", "5.3") at period ``T``."""
    for g in REPORTED_GAINS:
        if g.theorem == theorem and math.isclose(g.T, T, rel_tol=1e-9):
            return g
    known = ", ".join(f"{g.theorem}@T={g.T}" for g in REPORTED_GAINS)
    raise KeyError(f"no reported gains for Theorem {theorem} at T = {T}; known: {known}")


# ============================================================================================
# Tables
# ============================================================================================

_NUM = r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?"


def parse_cell(cell: str) -> float | tuple[float, float] | None:
    """The number a printed cell holds: a float, a (lo, hi) range ("81.20% ~ 86.58%"), or
    None for symbols ("√", "×", "-"). Units "%" and "s" are stripped (the column label says
    the unit)."""
    s = cell.strip().replace("−", "-")
    m = re.fullmatch(rf"({_NUM})\s*%?\s*~\s*({_NUM})\s*%?", s)
    if m:
        return float(m.group(1)), float(m.group(2))
    m = re.fullmatch(rf"({_NUM})\s*(?:%|s)?", s)
    if m:
        return float(m.group(1))
    return None


@dataclass(frozen=True)
class ThesisTable:
    """One results table, labels as printed (hierarchical labels as tuples of levels).

    ``cells[i][j]`` is the printed text of row i, column j (re-joined where the extraction split
    a number over two lines); ``values`` the float it holds (NaN for symbols and ranges; for a
    cell whose printed text is corrupt, the reading in ``readings``, flagged in ``uncertain``).
    ``reading`` says what the numbers are (e.g. which RMSE); ``units`` the unit.
    """

    id: str
    caption: str
    corner: str
    row_labels: tuple[tuple[str, ...], ...]
    col_labels: tuple[tuple[str, ...], ...]
    cells: tuple[tuple[str, ...], ...]
    reading: str
    units: str
    source: str
    readings: Mapping[tuple[int, int], float] = field(default_factory=lambda: _frozen_map())
    notes: tuple[str, ...] = ()
    uncertain: tuple[Uncertain, ...] = ()

    @property
    def values(self) -> np.ndarray:
        """Float array (rows × cols): the cell numbers, NaN where a cell is not one number."""
        out = np.full((len(self.cells), len(self.cells[0]) if self.cells else 0), np.nan)
        for i, row in enumerate(self.cells):
            for j, c in enumerate(row):
                if (i, j) in self.readings:
                    out[i, j] = self.readings[(i, j)]
                    continue
                v = parse_cell(c)
                if isinstance(v, float):
                    out[i, j] = v
        out.setflags(write=False)
        return out

    def row_names(self) -> tuple[str, ...]:
        """Row labels joined by ' / '."""
        return tuple(" / ".join(r) for r in self.row_labels)

    def col_names(self) -> tuple[str, ...]:
        """Column labels joined by ' / '."""
        return tuple(" / ".join(c) for c in self.col_labels)

    def cell(self, row: str, col: str) -> str:
        """The printed cell at the row and column whose joined labels are ``row``, ``col``."""
        return self.cells[self.row_names().index(row)][self.col_names().index(col)]

    def value(self, row: str, col: str) -> float:
        """The number at (``row``, ``col``) (NaN if the cell is not a single number)."""
        return float(self.values[self.row_names().index(row), self.col_names().index(col)])


_BITS = (("Word length", "4 bits"), ("Word length", "8 bits"),
         ("Word length", "12 bits"), ("Word length", "16 bits"))
_RMSE_READING = (
    "RMSE of front-wheel-angle tracking at T = 0.01 s, word lengths 4/8/12/16 bits. Two readings "
    "(spec ch5-thm52.md §5.3): (i) RMSE between the quantised run's front-wheel angle and the "
    "floating-point run's ('between a floating point implementation and finite word length', "
    "§5.3); (ii) RMSE of the tracking error of each finite-word-length run ('RMSE of front "
    "wheel angle tracking performance', §5.4). No floating-point row is printed; the "
    "quantisation protocol (what is quantised, scaling, rounding) is not given."
)
_TORQUE_ROWS = (("Driver torque", "6 sint N.M"), ("Driver torque", "16 sint N.M"),
                ("Driver torque", "22 sint N.M"))
_FDI = "Proposed MPC with FDI"
_CONV = "Conventional MPC without FDI"
_CH4_SD_NOTE = (
    "Every 'SD' in Tables 4-1…4-3 is about the size of MAE² (e.g. 0.132² = 0.0174 vs 0.017), not "
    "of MAE: probably a variance / mean-square error, not the SD of (4-44) [?] (spec ch4.md §6)."
)
_CH4_DRIVER_NOTE = (
    "Rows use 6/16/22 sin t N·m, but the setup list (thesis lines 2694-2709) gives 0.6/2/2.5 "
    "sin t N·m; the table values are taken as authoritative (spec ch4.md §3.7)."
)
_CH4_METRIC = (
    "MAE = (1/n)Σ|e_i| and SD = sqrt((1/n)Σ(e_i − μ)²) of the front-wheel tracking error e "
    "(reference minus actual, rad); FDI alarm √/× = has / has no detection capability; FDI time "
    "= first alarm time [s]; DPP = degraded performance percentage, 'proportion of actual front "
    "wheel angle to the reference front wheel angle' (formula not given)."
)

TABLES: tuple[ThesisTable, ...] = (
    # ---------------------------------------------------------------- Chapter 4
    ThesisTable(
        id="4-1",
        caption="The comparison results in Scenario 1 "
                "(Scenario 1: u is 50% of control effectiveness during t=3~4s)",
        corner="Driver torque",
        row_labels=_TORQUE_ROWS,
        col_labels=((_FDI, "MAE"), (_FDI, "SD"), (_FDI, "FDI alarm"), (_FDI, "FDI time"),
                    (_CONV, "MAE"), (_CONV, "SD"), (_CONV, "FDI alarm"), (_CONV, "FDI time")),
        cells=(
            ("0.0119", "2.139e-4", "√", "3.1s", "0.0154", "4.841e-4", "×", "-"),
            ("0.0318", "0.002", "√", "3.2s", "0.0438", "0.004", "×", "-"),
            ("0.0462", "0.007", "√", "3.4s", "0.0634", "0.008", "×", "-"),
        ),
        reading=_CH4_METRIC,
        units="MAE, SD: rad (not printed); FDI time: s",
        notes=("Text: 'average detection time is 3.23s' = mean(3.1, 3.2, 3.4).",
               _CH4_SD_NOTE, _CH4_DRIVER_NOTE),
        source="spec ch4.md §6 Table 4-1 (confidence HIGH); thesis lines 2770-2840",
    ),
    ThesisTable(
        id="4-2",
        caption="The comparison results in Scenario 2 "
                "(Scenario 2: u is 50% of control effectiveness after t=3.7s)",
        corner="Driver torque",
        row_labels=_TORQUE_ROWS,
        col_labels=((_FDI, "MAE"), (_FDI, "SD"), (_FDI, "FDI alarm"), (_FDI, "FDI time"),
                    (_FDI, "DPP"), (_CONV, "MAE"), (_CONV, "SD"), (_CONV, "FDI alarm"),
                    (_CONV, "FDI time"), (_CONV, "DPP")),
        cells=(
            ("0.031", "9.35e4", "√", "4.3s", "75.53%", "0.071", "0.007", "×", "-", "23.4%"),
            ("0.087", "0.007", "√", "4.2s", "72.70%", "0.222", "0.074", "×", "-", "12.96%"),
            ("0.132", "0.017", "√", "4.25s", "67.51%", "0.324", "0.159", "×", "-", "9.2%"),
        ),
        readings=_frozen_map({(0, 1): 9.35e-4}),
        reading=_CH4_METRIC,
        units="MAE, SD: rad (not printed); FDI time: s; DPP: %",
        notes=("Text: 'average degraded performance percentage is around 71.9%' = "
               "mean(75.53, 72.70, 67.51); conventional MPC 'less than 30%'; detection "
               "'0.5 s after the failure on average' (mean 4.25 s − 3.7 s = 0.55 s).",
               _CH4_SD_NOTE, _CH4_DRIVER_NOTE),
        uncertain=(Uncertain("row 6 sint, FDI SD printed '9.35e4'",
                             "exponent sign lost; read as 9.35e-4 (spec ch4.md §6)"),),
        source="spec ch4.md §6 Table 4-2 (confidence HIGH); thesis lines 2882-2970",
    ),
    ThesisTable(
        id="4-3",
        caption="The comparison results in Scenario 3 (Scenario 3: Gradual reduction in u from "
                "t=5s and finally u is 20% of control effectiveness after t=10s)",
        corner="Driver torque",
        row_labels=_TORQUE_ROWS,
        col_labels=((_FDI, "MAE"), (_FDI, "SD"), (_FDI, "FDI alarm"), (_FDI, "FDI time"),
                    (_FDI, "DPP"), (_CONV, "MAE"), (_CONV, "SD"), (_CONV, "FDI alarm"),
                    (_CONV, "FDI time"), (_CONV, "DPP")),
        cells=(
            ("0.019", "4.72e4", "√", "6s", "81.20% ~ 86.58%", "0.053", "0.005", "×", "-",
             "21.53% ~ 37.88%"),
            ("0.0565", "0.0122", "√", "5.6s", "77.92% ~ 86.09%", "0.1553", "0.044", "×", "-",
             "18.76% ~ 31.1%"),
            ("0.101", "0.012", "√", "5.75s", "73.69% ~ 79.18%", "0.211", "0.080", "×", "-",
             "12.88% ~ 31.05%"),
        ),
        readings=_frozen_map({(0, 1): 4.72e-4}),
        reading=_CH4_METRIC + " DPP printed as a min ~ max range.",
        units="MAE, SD: rad (not printed); FDI time: s; DPP: %",
        notes=("Cells split over two lines in the extraction were re-joined: '0.056⏎5'→0.0565, "
               "'0.012⏎2'→0.0122, '0.00⏎5'→0.005, '0.155⏎3'→0.1553, '0.04⏎4'→0.044, "
               "'0.08⏎0'→0.080.",
               "Text claims FDI DPP 'between 77.60% and 83.95%' and conventional 'less than "
               "30%': neither matches the table (73.69-86.58 %, up to 37.88 %).",
               _CH4_SD_NOTE, _CH4_DRIVER_NOTE),
        uncertain=(Uncertain("row 6 sint, FDI SD printed '4.72e4'",
                             "exponent sign lost; read as 4.72e-4 (spec ch4.md §6)"),
                   Uncertain("re-joined digits", "confidence MEDIUM-HIGH (spec ch4.md §6)")),
        source="spec ch4.md §6 Table 4-3; thesis lines 3008-3128",
    ),
    ThesisTable(
        id="4-4",
        caption="MAE and SD values with D = 20 and D = 30",
        corner="PSOs",
        row_labels=tuple((alg, stat) for alg in ("SMPC-PSO", "SMPC-CPSO", "SMPC-CLPSO",
                                                  "SMPC-HCLPSO", "SMPC-DE")
                         for stat in ("Mean", "Std")),
        col_labels=(("D = 20",), ("D = 30",)),
        cells=(("0.0610", "0.0523"), ("0.1232", "0.1400"),
               ("0.0122", "0.0123"), ("0.0441", "0.0451"),
               ("0.1021", "0.0985"), ("0.0132", "0.0104"),
               ("0.0207", "0.0279"), ("0.0047", "0.0020"),
               ("0.1710", "0.1689"), ("0.0377", "0.0237")),
        reading="'Mean' = MAE and 'Std' = SD of the front-wheel tracking error (cross-checked: "
                "the SMPC-CPSO row equals Table 4-5's Np = 20, Nc = 4, N = 10 row and "
                "Table 4-7). τ_d = 16 sin(t) N·m, 10 particles, dimension 4.",
        units="rad (not printed)",
        notes=("No EPSO row although EPSO is listed among the compared optimisers.",
               "D = 20 / 30 conflicts with 'the dimension was 4'; unexplained [?]."),
        uncertain=(Uncertain("row/value mapping",
                             "extraction lists five Mean/Std pairs then labels; mapping "
                             "MEDIUM-HIGH confidence (spec ch4.md §6)"),),
        source="spec ch4.md §6 Table 4-4; thesis lines 3824-3905",
    ),
    ThesisTable(
        id="4-5",
        caption="The tracking error in varying prediction horizon and control horizon",
        corner="",
        row_labels=tuple((f"row {i}",) for i in range(1, 13)),
        col_labels=(("Np",), ("Nc",), ("particles",), ("SD",), ("MAE",), ("Max error",)),
        cells=(("4", "4", "10", "0.1355", "0.0863", "0.1526"),
               ("8", "4", "10", "0.1135", "0.0643", "0.1301"),
               ("12", "4", "10", "0.1082", "0.0409", "0.1233"),
               ("14", "4", "10", "0.1263", "0.0422", "0.1451"),
               ("16", "4", "10", "0.0584", "0.0234", "0.0852"),
               ("20", "4", "10", "0.0441", "0.0122", "0.0572"),
               ("22", "4", "10", "0.0661", "0.0135", "0.1087"),
               ("24", "4", "10", "0.1661", "0.0536", "0.8207"),
               ("20", "2", "10", "0.0968", "0.0315", "0.4573"),
               ("20", "6", "10", "0.0392", "0.0104", "0.0518"),
               ("20", "10", "10", "0.0323", "0.0134", "0.0494"),
               ("20", "14", "10", "0.0383", "0.0180", "0.0483")),
        reading="SMPC-CPSO tracking error: SD, MAE and maximum absolute error; τ_d = 16 sin(t), "
                "t = 15 s, F(t) = 0.6 on 3 ≤ t ≤ 7 (Case III).",
        units="rad (not printed)",
        notes=("Column headers printed '𝑁o | 𝑁. | 𝑁U' = prediction horizon, control horizon, "
               "number of particles (glyph decoding, spec ch4.md header).",
               "Text selects Np = 20, Nc = 4 ('not sensitive to Nc'), though Nc = 6 has lower "
               "MAE and SD and Nc = 10 the lowest SD."),
        source="spec ch4.md §6 Table 4-5 (confidence HIGH); thesis lines 3978-4141",
    ),
    ThesisTable(
        id="4-6",
        caption="The tracking error in varying number of particles",
        corner="",
        row_labels=tuple((f"row {i}",) for i in range(1, 6)),
        col_labels=(("Np",), ("Nc",), ("particles",), ("SD",), ("MAE",), ("Max error",)),
        cells=(("20", "4", "2", "0.3465", "0.4100", "0.8142"),
               ("20", "4", "6", "0.2085", "0.2177", "0.3157"),
               ("20", "4", "10", "0.0441", "0.0123", "0.0573"),
               ("20", "4", "14", "0.0449", "0.0199", "0.0672"),
               ("20", "4", "18", "0.0421", "0.0191", "0.0450")),
        reading="As Table 4-5 (SMPC-CPSO, Case III).",
        units="rad (not printed)",
        notes=("The nominal configuration (20, 4, 10) reads MAE 0.0123 / Max 0.0573 here and "
               "0.0122 / 0.0572 in Table 4-5 (run noise).",
               "Text refers to 'Table 4-5' for the particle sweep; it means Table 4-6."),
        source="spec ch4.md §6 Table 4-6 (confidence HIGH); thesis lines 4144-4230",
    ),
    ThesisTable(
        id="4-7",
        caption="Tracking performance in different controller algorithms",
        corner="Performance",
        row_labels=(("SD",), ("MAE",)),
        col_labels=(("MPC",), ("SMPC",), ("SMPC-CPSO",)),
        cells=(("0.093", "0.081", "0.044"), ("0.064", "0.054", "0.012")),
        reading="SD and MAE of the front-wheel tracking error, Case IV (setup not restated; its "
                "SMPC-CPSO numbers equal the Case III Np = 20 / Nc = 4 / N = 10 row, so it "
                "most likely uses the Case III setup [?]).",
        units="rad (not printed)",
        uncertain=(Uncertain("Case IV setup", "not restated in the thesis (spec ch4.md §5.3)"),),
        source="spec ch4.md §6 Table 4-7 (confidence HIGH); thesis lines 4246-4269",
    ),
    # ---------------------------------------------------------------- Chapter 5
    ThesisTable(
        id="5-1",
        caption="The comparison results in varying word length",
        corner="Word length",
        row_labels=(("RMSE", "δ-domain"), ("RMSE", "q-domain")),
        col_labels=_BITS,
        cells=(("1.3790", "0.4978", "0.0650", "0.0600"),
               ("1.2254", "0.7862", "0.2390", "0.0230")),
        reading=_RMSE_READING + " §5.3 scheme: Theorem 5.1 observer + δ-MPC.",
        units="not printed (probably rad of front-wheel angle)",
        notes=("Text: 'δ approach is better than q approach at word lengths of 8, 12 and 16 "
               "bits'; at 16 bits q is better (0.0230 < 0.0600), and the next paragraph says "
               "'q approach is more accurate than δ approach at longer word length'.",),
        source="spec ch5-thm51.md §6.2; thesis lines 5144-5185",
    ),
    ThesisTable(
        id="5-2",
        caption="The comparison results in varying word length",
        corner="Word length",
        row_labels=(("RMSE", "δ-domain"), ("RMSE", "q-domain")),
        col_labels=_BITS,
        cells=(("0.333", "0.162", "0.0234", "0.0255"),
               ("0.233", "0.262", "0.0522", "0.0422")),
        reading=_RMSE_READING + " §5.4 scheme: Theorem 5.2 observer + FTC law + δ-MPC; fault "
                "scenario not stated (f₃ likely [?]).",
        units="not printed (probably rad of front-wheel angle)",
        notes=("δ better at 8, 12, 16 bits, q better at 4 bits (matches the text).",
               "Neither row is monotone: δ 12-bit (0.0234) < 16-bit (0.0255); q 4-bit (0.233) "
               "< 8-bit (0.262)."),
        uncertain=(Uncertain("fault scenario of the word-length run",
                             "not stated (spec ch5-thm52.md §5.3)"),),
        source="spec ch5-thm52.md §5.1-5.3; thesis lines 6606-6649",
    ),
    ThesisTable(
        id="5-3",
        caption="MAE and SD of the tracking error based on different methods",
        corner="Performance",
        row_labels=(("δ-MPC", "MAE"), ("δ-MPC", "SD"), ("MPC", "MAE"), ("MPC", "SD"),
                    ("PD", "MAE"), ("PD", "SD")),
        col_labels=(("5%",), ("15%",), ("25%",)),
        cells=(("0.0015", "0.0030", "0.0045"), ("0.0033", "0.0065", "0.0119"),
               ("0.0077", "0.0071", "0.0061"), ("0.0160", "0.0143", "0.0126"),
               ("0.0247", "0.0192", "0.0210"), ("0.0307", "0.0342", "0.0359")),
        reading="(5-132): MAE = Σ|y_i − r_i|/n and SD = sqrt(Σ(e_i − ē)²/(n − 1)) (sample SD) "
                "of the front-wheel tracking error, under 5/15/25 % parameter variation of A "
                "(§5.5 robustness scenario: r = 0.2, Ny = 6, Nu = 2, disturbance 0.05 sin(t) "
                "from t = 8 s). δ-MPC = minimax δ-MPC + FTC; 'MPC' = nominal or shift-operator "
                "MPC (ambiguous); PD = PD controller, gains not given.",
        units="rad (not printed)",
        notes=("Ordering δ-MPC < MPC < PD holds in every column for both metrics (the "
               "reproducible claim).",
               "MPC's MAE and SD decrease as the variation grows; PD's MAE is non-monotone."),
        uncertain=(Uncertain("row-to-method assignment",
                             "follows print order (spec ch5-thm53.md §5)"),
                   Uncertain("how the % variation of A is applied", "not stated")),
        source="spec ch5-thm53.md §4.3 and §5; thesis lines 8370-8490",
    ),
    ThesisTable(
        id="5-4",
        caption="The comparison results in varying word length",
        corner="Word length",
        row_labels=(("RMSE", "δ-domain"), ("RMSE", "q-domain")),
        col_labels=_BITS,
        cells=(("0.326", "0.154", "0.0294", "0.0280"),
               ("0.298", "0.225", "0.0529", "0.0420")),
        reading=_RMSE_READING + " §5.5 scheme: Theorem 5.3 observer + minimax δ-MPC.",
        units="not printed (probably rad of front-wheel angle)",
        notes=("q better at 4 bits; text claims δ better 'at word lengths of 8, 12 and 16 bits' "
               "(consistent with the table).",),
        source="spec ch5-thm53.md §4.5; thesis lines 8508-8550",
    ),
)


def table(table_id: str) -> ThesisTable:
    """A thesis table by id, e.g. ``table("5-1")``."""
    for t in TABLES:
        if t.id == table_id:
            return t
    raise KeyError(f"no table {table_id!r}; known: {', '.join(t.id for t in TABLES)}")


# ============================================================================================
# Simulation settings
# ============================================================================================


@dataclass(frozen=True)
class SimSettings:
    """The thesis's settings for one section's simulation or experiment (None: not given).

    ``T`` lists every sampling period the section uses, main one first. ``u_max``/``du_max``
    are symmetric limits (u in V, Δu per sample). ``eps`` holds the printed ε values,
    ``pd_gains`` the steering-wheel feedback-motor PD gains; ``other`` anything else printed.
    """

    key: str
    title: str
    T: tuple[float, ...] | None
    duration: float | None
    Ny: int | None
    Nu: int | None
    lam: float | None
    u_max: float | None
    du_max: float | None
    V_x: float | None
    theta: float | None
    eps: Mapping[str, float]
    driver_torque: str | None
    pd_gains: Mapping[str, float]
    reference: str | None
    fault_ids: tuple[str, ...]
    other: Mapping[str, Any]
    not_given: tuple[str, ...]
    source: str
    uncertain: tuple[Uncertain, ...] = ()


_PD = _frozen_map({"k_p": 3.6, "k_d": 1.5})
_VEH8 = "8-DOF vehicle model [52] with Dugoff tyres (parameters not given)"

SETTINGS: tuple[SimSettings, ...] = (
    SimSettings(
        key="4.3", title="§4.3.4.1 FDI-based constrained MPC (ATSKF), simulation",
        T=None, duration=None, Ny=None, Nu=None, lam=None, u_max=5.0, du_max=0.2, V_x=20.0,
        theta=None, eps=_frozen_map(),
        driver_torque="τ_d = 6/16/22 sin(t) N·m in figures and tables (setup list: 0.6, 2, "
                      "2.5 sin(t) N·m)",
        pd_gains=_PD, reference="steering-wheel angle from the driver torque (model not given)",
        fault_ids=("sc1", "sc2", "sc3"),
        other=_frozen_map({"delta_f_limit_rad": 45 * math.pi / 180,
                           "cost": "unit weights, J = (y − r)ᵀ(y − r) + ΔuᵀΔu (4-34)"}),
        not_given=("T", "Np", "Nc", "weights", "duration", "ATSKF tuning (Q_x, R, Q_γ, P(0), "
                   "α_min, α_max)", "threshold ε and window L of the hypothesis test",
                   "steering-wheel / driver model"),
        source="spec ch4.md §3.7 and §5.1; thesis lines 2683-2719",
        uncertain=(Uncertain("driver torque amplitudes",
                             "setup 0.6/2/2.5 vs results 6/16/22 sin t N·m"),),
    ),
    SimSettings(
        key="4.3-experiment", title="§4.3.5 experiment on the quarter-car SbW rig",
        T=None, duration=None, Ny=None, Nu=None, lam=None, u_max=None, du_max=None, V_x=None,
        theta=None, eps=_frozen_map(), driver_torque=None, pd_gains=_frozen_map(),
        reference="δ_f = 0.3 sin(π/4) rad as printed; almost certainly 0.3 sin(πt/4)",
        fault_ids=("sc1", "sc2", "sc3"),
        other=_frozen_map({"results": "figures 4-4…4-6 only, no numbers"}),
        not_given=("T", "horizons", "all numeric results"),
        source="spec ch4.md §5.2; thesis lines 3131-3180",
        uncertain=(Uncertain("reference", "'0.3 sin(π/4)' is a constant; read 0.3 sin(πt/4)"),),
    ),
    SimSettings(
        key="4.4", title="§4.4.4 sliding-mode predictive control with chaotic PSO",
        T=(0.01,), duration=15.0, Ny=20, Nu=4, lam=None, u_max=2.5, du_max=0.2, V_x=20.0,
        theta=None, eps=_frozen_map(), driver_torque="τ_d = 16 sin(t) N·m (Cases I, III)",
        pd_gains=_PD,
        reference="Case II: steering-wheel angle switched between 0.3 and −0.4 at t = 1, 7, 9, "
                  "14 s",
        fault_ids=("caseII", "caseIII"),
        other=_frozen_map({
            "G": 10.0, "K_I": 20.0,
            "limits_apply_to": "u_p (predictive part) only: −2.5 ≤ u_p ≤ 2.5, −0.2 ≤ Δu_p ≤ 0.2",
            "caseII_horizons": "Np = 12, Nc = 4",
            "cpso_caseI": "10 particles, dimension 4, c1 = c2 = 2, w = 0.5 + rand/2",
            "cpso_caseII": "10 particles, c1 = c2 = 2.05, δ1 = δ2 = 10^? (exponent unreadable)",
            "selected": "Np = 20, Nc = 4, N = 10 particles (Tables 4-5, 4-6)",
            "vehicle": _VEH8,
        }),
        not_given=("λ of (4-68)", "PSO iterations per sample", "velocity clamp",
                   "penalty exponent 10^?", "level before t = 1 s in Case II"),
        source="spec ch4.md §4.8 and §5.3; thesis lines 3760-3790, 3805-3825, 3910-3975",
        uncertain=(Uncertain("δ1 = δ2 = '10q'", "exponent glyph unreadable"),),
    ),
    SimSettings(
        key="5.3", title="§5.3.3 Theorem 5.1 observer + δ-MPC",
        T=(0.01, 0.001, 0.1, 1.0), duration=10.0, Ny=20, Nu=4, lam=1.0, u_max=2.5,
        du_max=0.2, V_x=20.0, theta=-1.1,
        eps=_frozen_map({"eps1": 0.1, "eps2": 0.1, "eps3": -100.0}),
        driver_torque="τ_d = 16 sin(t) N·m", pd_gains=_PD,
        reference="steering-wheel angle (driver/steering-wheel model not given)",
        fault_ids=("f1", "f2", "f3"),
        other=_frozen_map({"E_delta": "E_δ = B_δ", "vehicle": _VEH8,
                           "T_note": "main T = 0.01; Fig 5-5 compares T = 0.001, 0.01, 0.1, 1"}),
        not_given=("plant of the reported 6-state gains", "steering-wheel subsystem",
                   "vehicle parameters"),
        source="spec ch5-thm51.md §6.1; thesis lines 5006-5068",
        uncertain=(Uncertain("eps3 = −100", "violates ε > 0 (Lemma 5.2) and 1 + T·eps3 = 0"),),
    ),
    SimSettings(
        key="5.4", title="§5.4.4 Theorem 5.2 observer + FTC law + δ-MPC",
        T=(0.01, 0.001, 0.1), duration=10.0, Ny=20, Nu=4, lam=1.0, u_max=2.5, du_max=0.2,
        V_x=20.0, theta=None, eps=_frozen_map({"eps1": 0.1, "eps2": 0.1}),
        driver_torque="τ_d = 16 sin(t) N·m", pd_gains=_PD,
        reference="steering-wheel angle (driver/steering-wheel model not given)",
        fault_ids=("f1", "f2", "f3", "f4", "f5"),
        other=_frozen_map({"E_delta": "E_δ = B_δ",
                           "model_uncertainty": "w(t_k) = 0.05 * A_δ x_f(t_k)",
                           "Ny_T_note": "'within 0.2 s the driver's intention doesn't change' "
                                        "(Ny·T = 0.2 s)",
                           "limits_printed_strict": "−2.5 < u < 2.5, −0.2 < Δu < 0.2",
                           "vehicle": _VEH8}),
        not_given=("plant of the reported 6-state gains", "steering-wheel subsystem",
                   "vehicle parameters", "fault used in Fig 5-14 and Table 5-2"),
        source="spec ch5-thm52.md §4.1; thesis lines 5266, 6385-6450",
        uncertain=(Uncertain("eps1 = eps2 = 0.1", "appear nowhere in (5-76): no effect"),),
    ),
    SimSettings(
        key="5.5", title="§5.5.3 Theorem 5.3 + minimax δ-MPC, scenario 1 (faults)",
        T=(0.01, 0.001), duration=10.0, Ny=None, Nu=None, lam=None, u_max=2.5, du_max=0.2,
        V_x=12.0, theta=None, eps=_frozen_map(),
        driver_torque="'desired steering angle … τ_d = 1.6 sin(t) N·m' (angle called a torque)",
        pd_gains=_frozen_map(), reference="τ_d = 1.6 sin(t) (see driver_torque)",
        fault_ids=("f1", "f2", "f3", "f4", "f5"),
        other=_frozen_map({"vehicle": "8-DOF vehicle model [52] (parameters not given)",
                           "cost_weights": "Γ_y not given; no R weight on Δ𝒰 (implicitly I)"}),
        not_given=("Ny, Nu of scenario 1", "G (disturbance input)", "E_i, M_i, r_i",
                   "w_min / w_max", "Γ_y", "ε values"),
        source="spec ch5-thm53.md §4.1-4.2; thesis lines 8284-8330",
        uncertain=(Uncertain("τ_d = 1.6 sin(t) N·m", "called 'desired steering angle' but "
                             "printed with torque units"),),
    ),
    SimSettings(
        key="5.5-robustness", title="§5.5.3 scenario 2: robustness (Table 5-3)",
        T=None, duration=None, Ny=6, Nu=2, lam=None, u_max=2.5, du_max=0.2, V_x=12.0,
        theta=None, eps=_frozen_map(), driver_torque=None, pd_gains=_frozen_map(),
        reference="r(t_k) = 0.2", fault_ids=("robust",),
        other=_frozen_map({"parameter_variation_A": (0.05, 0.15, 0.25),
                           "disturbance": "V(t_k) = 0.05 sin(t) * ones(6,1) from t = 8 s",
                           "metrics": "(5-132) MAE, sample SD (n − 1)",
                           "methods": ("δ-MPC", "MPC", "PD")}),
        not_given=("T (0.01 implied)", "duration (10 s implied)", "PD gains",
                   "how the variation of A is applied", "meaning of 'MPC'"),
        source="spec ch5-thm53.md §4.3; thesis lines 8370-8420",
        uncertain=(Uncertain("fault", "'with fault f₃(t)' (item b) vs 'permanent failure' "
                             "0.2 sin(t), t ≥ 5 (item d, (5-131))"),
                   Uncertain("ones(6,1)", "does not match n = 2")),
    ),
    SimSettings(
        key="5.5-experiment", title="§5.5.4 experiment on the SbW rig",
        T=(0.01,), duration=None, Ny=None, Nu=None, lam=None, u_max=6.4, du_max=None,
        V_x=None, theta=None, eps=_frozen_map(), driver_torque=None, pd_gains=_frozen_map(),
        reference="0.3 sin(πt/4)", fault_ids=("fa1", "fa2", "fa3", "fa4", "fa5"),
        other=_frozen_map({"disturbance": "u(k) = 0.2 sin(πt/4) fed into the steering motor "
                                          "as a voltage disturbance",
                           "baseline": "nominal MPC"}),
        not_given=("horizons", "numeric results"),
        source="spec ch5-thm53.md §4.6; thesis lines 8555-8612",
    ),
)


def settings(key: str) -> SimSettings:
    """A section's settings by key ("4.3", "4.4", "5.3", "5.4", "5.5", "5.5-robustness" …)."""
    for s in SETTINGS:
        if s.key == key:
            return s
    raise KeyError(f"no settings {key!r}; known: {', '.join(s.key for s in SETTINGS)}")


# ============================================================================================
# Faults and disturbances
# ============================================================================================

FAULT_KINDS = ("window", "step_sine", "pulses", "loe_ramp", "effectiveness")


@dataclass(frozen=True)
class FaultDef:
    """A fault scenario as printed.

    ``kind`` and ``params`` are a structured reading of ``formula`` (t in s):

    * ``window``: f = amplitude for t_start ≤ t ≤ t_end (t_end = None: for ever), else 0;
    * ``step_sine``: f = offset + amplitude·sin(omega·t) for t ≥ t_start, else 0;
    * ``pulses``: f = amplitude at the instants ``times``, else 0 (duration of a pulse not
      printed; one sample is the literal reading);
    * ``loe_ramp``: f = −rate·t·u (additive, proportional to the input: effectiveness 1 − rate·t);
    * ``effectiveness``: multiplicative u_applied = F(t)·u, F given by ``params`` pieces.

    ``additive`` tells whether f enters additively through E_δ (Ch. 5) or multiplies u (Ch. 4).
    """

    section: str
    id: str
    name: str
    formula: str
    kind: str
    params: Mapping[str, Any]
    additive: bool
    source: str
    uncertain: tuple[Uncertain, ...] = ()


_PULSE_FLAG = Uncertain("pulse width", "'t = 5' read literally as one sample at that instant; a "
                                       "step is also plausible (spec ch5-thm52.md §4.2)")
_F3_FLAG = Uncertain("onset and which u", "no onset printed (t = 0 assumed); u_f or nominal u "
                                          "not stated")

FAULTS: tuple[FaultDef, ...] = (
    # Chapter 4 (multiplicative effectiveness F = 1 + γ)
    FaultDef("4.3", "sc1", "Scenario 1", "u is 50% of control effectiveness during t = 3~4 s",
             "effectiveness", _frozen_map({"pieces": ((3.0, 4.0, 0.5),), "otherwise": 1.0}),
             False, "spec ch4.md §5.1; thesis lines 2715-2716"),
    FaultDef("4.3", "sc2", "Scenario 2", "u is 50% of control effectiveness after t = 3.7 s",
             "effectiveness", _frozen_map({"pieces": ((3.7, None, 0.5),), "otherwise": 1.0}),
             False, "spec ch4.md §5.1; thesis line 2717"),
    FaultDef("4.3", "sc3", "Scenario 3",
             "Gradual reduction in u from t = 5 s and finally u is 20% of control effectiveness "
             "after t = 10 s", "effectiveness",
             _frozen_map({"ramp": (5.0, 1.0, 10.0, 0.2), "pieces": ((10.0, None, 0.2),),
                          "otherwise": 1.0}),
             False, "spec ch4.md §5.1; thesis lines 2718-2719",
             (Uncertain("ramp shape", "not given; linear F = 1 − 0.8(t − 5)/5 on [5, 10] "
                                      "assumed (spec ch4.md §5.1)"),)),
    FaultDef("4.4", "caseII", "Case II weighting",
             "F(t) = 0.6 for 1 ≤ t ≤ 5; 1 − 0.5*sin(4π) for 10 ≤ t ≤ 14; 1 otherwise",
             "effectiveness",
             _frozen_map({"pieces": ((1.0, 5.0, 0.6), (10.0, 14.0, "1 - 0.5*sin(4*pi)")),
                          "otherwise": 1.0}),
             False, "spec ch4.md §5.3; thesis lines 3924-3930",
             (Uncertain("sin(4π)", "constant 0 as printed; probably 1 − 0.5 sin(4πt) (F > 1 "
                                   "half the time) or 1 − 0.5|sin(4πt)|"),)),
    FaultDef("4.4", "caseIII", "Case III weighting", "F(t) = 0.6 for 3 ≤ t ≤ 7; 1 otherwise",
             "effectiveness", _frozen_map({"pieces": ((3.0, 7.0, 0.6),), "otherwise": 1.0}),
             False, "spec ch4.md §5.3; thesis lines 3964-3970"),
    # §5.3
    FaultDef("5.3", "f1", "transient (EMI, radiation, temperature)",
             "f1(t) = 0.05 for 4 ≤ t ≤ 5; 0 else", "window",
             _frozen_map({"amplitude": 0.05, "t_start": 4.0, "t_end": 5.0}),
             True, "spec ch5-thm51.md §6.1(h); thesis lines 5033-5040"),
    FaultDef("5.3", "f2", "permanent (battery disconnection)",
             "f2(t) = 0.01 + 0.02 sin(t) for t ≥ 5; 0 else", "step_sine",
             _frozen_map({"offset": 0.01, "amplitude": 0.02, "omega": 1.0, "t_start": 5.0}),
             True, "spec ch5-thm51.md §6.1(h); thesis lines 5043-5053"),
    FaultDef("5.3", "f3", "gradual loss of effectiveness",
             "f3(t) = −0.08t·u (u is 20% of control effectiveness at t = 10 s)", "loe_ramp",
             _frozen_map({"rate": 0.08}), True,
             "spec ch5-thm51.md §6.1(h); thesis lines 5055-5058", (_F3_FLAG,)),
    # §5.4
    FaultDef("5.4", "f1", "transient (EMI, radiation, temperature)",
             "f1(t) = 0.02 for 4 ≤ t ≤ 8; 0 otherwise", "window",
             _frozen_map({"amplitude": 0.02, "t_start": 4.0, "t_end": 8.0}),
             True, "spec ch5-thm52.md §4.2; thesis lines 6405-6412"),
    FaultDef("5.4", "f2", "wheels driven by road forces after motor breakdown",
             "f2(t) = 0.01 + 0.02 sin(t) for t ≥ 5; 0 otherwise", "step_sine",
             _frozen_map({"offset": 0.01, "amplitude": 0.02, "omega": 1.0, "t_start": 5.0}),
             True, "spec ch5-thm52.md §4.2; thesis lines 6414-6421"),
    FaultDef("5.4", "f3", "gradual loss of effectiveness (battery disconnection)",
             "f3(t) = −0.08t·u (u is 20% of control effectiveness at t = 10 s)", "loe_ramp",
             _frozen_map({"rate": 0.08}), True,
             "spec ch5-thm52.md §4.2; thesis lines 6424-6430", (_F3_FLAG,)),
    FaultDef("5.4", "f4", "abrupt (rotor bar breakage)", "f4(t) = 0.05 for t = 3; 0 otherwise",
             "pulses", _frozen_map({"amplitude": 0.05, "times": (3.0,)}),
             True, "spec ch5-thm52.md §4.2; thesis lines 6432-6438", (_PULSE_FLAG,)),
    FaultDef("5.4", "f5", "periodic pulses (magnetic disturbance, bearing spall)",
             "f5(t) = 0.1 for t = 1,2,3,4,5,6,7,7 s; 0 otherwise (sic '7,7')", "pulses",
             _frozen_map({"amplitude": 0.1, "times": (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0)}),
             True, "spec ch5-thm52.md §4.2; thesis lines 6440-6446",
             (_PULSE_FLAG, Uncertain("instants", "printed '1,…,7,7': read 1…7 (or 1…8)"))),
    # §5.5
    FaultDef("5.5", "f1", "fluctuating actuator failure", "f1(t) = 0.04 for t = 5; 0 else",
             "pulses", _frozen_map({"amplitude": 0.04, "times": (5.0,)}),
             True, "spec ch5-thm53.md §4.1; thesis lines 8297-8301", (_PULSE_FLAG,)),
    FaultDef("5.5", "f2", "lock-in-place failure", "f2(t) = 0.02 for 4 ≤ t ≤ 7; 0 else",
             "window", _frozen_map({"amplitude": 0.02, "t_start": 4.0, "t_end": 7.0}),
             True, "spec ch5-thm53.md §4.1; thesis lines 8302-8306"),
    FaultDef("5.5", "f3", "loss of effectiveness",
             "f3(t) = −0.08t·u (u gradually reduced until it reaches 20% at t = 10 s)",
             "loe_ramp", _frozen_map({"rate": 0.08}), True,
             "spec ch5-thm53.md §4.1; thesis lines 8307-8310", (_F3_FLAG,)),
    FaultDef("5.5", "f4", "permanent failure", "f4(t) = 0.05 sin(t) for t ≥ 3; 0 else",
             "step_sine",
             _frozen_map({"offset": 0.0, "amplitude": 0.05, "omega": 1.0, "t_start": 3.0}),
             True, "spec ch5-thm53.md §4.1; thesis lines 8311-8315"),
    FaultDef("5.5", "f5", "periodic failure", "f5(t) = 0.1 for t = 1,2,3,4,5,6,7,8 s; 0 else",
             "pulses",
             _frozen_map({"amplitude": 0.1, "times": (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0)}),
             True, "spec ch5-thm53.md §4.1; thesis lines 8316-8321", (_PULSE_FLAG,)),
    FaultDef("5.5-robustness", "robust", "permanent failure (robustness run, (5-131))",
             "f(t) = 0.2 sin(t) for t ≥ 5; 0 else", "step_sine",
             _frozen_map({"offset": 0.0, "amplitude": 0.2, "omega": 1.0, "t_start": 5.0}),
             True, "spec ch5-thm53.md §4.3(d); thesis lines 8382-8387",
             (Uncertain("which fault", "item b says 'with fault f₃(t)'"),)),
    # §5.5.4 experiment
    FaultDef("5.5-experiment", "fa1", "experimental fault 1", "f_a1 = 0.2 at t = 5", "pulses",
             _frozen_map({"amplitude": 0.2, "times": (5.0,)}), True,
             "spec ch5-thm53.md §4.6; thesis lines 8564-8612", (_PULSE_FLAG,)),
    FaultDef("5.5-experiment", "fa2", "experimental fault 2", "f_a2 = 0.15 for 4 ≤ t ≤ 8",
             "window", _frozen_map({"amplitude": 0.15, "t_start": 4.0, "t_end": 8.0}), True,
             "spec ch5-thm53.md §4.6; thesis lines 8564-8612"),
    FaultDef("5.5-experiment", "fa3", "experimental fault 3", "f_a3 = −0.08t·u", "loe_ramp",
             _frozen_map({"rate": 0.08}), True,
             "spec ch5-thm53.md §4.6; thesis line 8589", (_F3_FLAG,)),
    FaultDef("5.5-experiment", "fa4", "experimental fault 4", "f_a4 = 0.2 sin(t) for t ≥ 4",
             "step_sine",
             _frozen_map({"offset": 0.0, "amplitude": 0.2, "omega": 1.0, "t_start": 4.0}), True,
             "spec ch5-thm53.md §4.6; thesis lines 8564-8612"),
    FaultDef("5.5-experiment", "fa5", "experimental fault 5",
             "f_a5 = 0.5 at t = 1,2,3,4,5,6,7,8,9 s", "pulses",
             _frozen_map({"amplitude": 0.5, "times": tuple(float(k) for k in range(1, 10))}),
             True, "spec ch5-thm53.md §4.6; thesis lines 8564-8612", (_PULSE_FLAG,)),
)


def faults(section: str) -> tuple[FaultDef, ...]:
    """The fault scenarios of a section key ("4.3", "4.4", "5.3", "5.4", "5.5", …)."""
    out = tuple(f for f in FAULTS if f.section == section)
    if not out:
        known = ", ".join(sorted({f.section for f in FAULTS}))
        raise KeyError(f"no faults for section {section!r}; known: {known}")
    return out


@dataclass(frozen=True)
class DisturbanceDef:
    """A disturbance or parameter variation of a robustness test, as printed."""

    section: str
    id: str
    formula: str
    kind: str
    params: Mapping[str, Any]
    source: str
    uncertain: tuple[Uncertain, ...] = ()


DISTURBANCES: tuple[DisturbanceDef, ...] = (
    DisturbanceDef("5.4", "w_model", "w(t_k) = 0.05 * A_δ x_f(t_k)", "state_proportional",
                   _frozen_map({"gain": 0.05, "matrix": "A_delta", "state": "x_f"}),
                   "spec ch5-thm52.md §4.1(a); thesis line 6392",
                   (Uncertain("'matched'", "called a matched uncertainty, but 0.05 A_δ x_f is "
                                           "not in range(B_δ) in general"),)),
    DisturbanceDef("5.4", "w1", "w1(t_k) = 0.1 * ones(6,1), step from t = 3.5 s", "step",
                   _frozen_map({"amplitude": 0.1, "t_start": 3.5, "shape": (6, 1)}),
                   "spec ch5-thm52.md §4.4 (Fig 5-13); thesis lines 6558-6566"),
    DisturbanceDef("5.4", "w2", "w2(t_k) = 0.1 sin(2t) * ones(6,1), from t = 6.5 s", "sine",
                   _frozen_map({"amplitude": 0.1, "omega": 2.0, "t_start": 6.5,
                                "shape": (6, 1)}),
                   "spec ch5-thm52.md §4.4 (Fig 5-13); thesis lines 6558-6566"),
    DisturbanceDef("5.5-robustness", "V", "V(t_k) = 0.05 sin(t) * ones(6,1), from t = 8 s",
                   "sine", _frozen_map({"amplitude": 0.05, "omega": 1.0, "t_start": 8.0,
                                        "shape": (6, 1)}),
                   "spec ch5-thm53.md §4.3(b); thesis lines 8375-8377",
                   (Uncertain("ones(6,1)", "n = 2 in §5.5; leftover of the 6-state model or "
                                           "the Ny = 6 horizon"),)),
    DisturbanceDef("5.5-robustness", "dA", "parameter variations of A of 5%, 15% and 25%",
                   "parameter_variation",
                   _frozen_map({"matrix": "A", "levels": (0.05, 0.15, 0.25)}),
                   "spec ch5-thm53.md §4.3(a); thesis line 8374",
                   (Uncertain("how applied", "not stated (all entries scaled, or b/J only)"),)),
    DisturbanceDef("4.4", "dABC", "parameter variations of A, B and C of 5%, 15% and 25%",
                   "parameter_variation",
                   _frozen_map({"matrix": ("A", "B", "C"), "levels": (0.05, 0.15, 0.25)}),
                   "spec ch4.md §5.3 (Case II); thesis lines 3919-3922",
                   (Uncertain("levels", "text later says '5% and 10%'"),)),
    DisturbanceDef("4.4", "output_noise",
                   "disturbance with mean 0.01 rad and SD 0.01 added to the system output",
                   "output_noise", _frozen_map({"mean": 0.01, "sd": 0.01}),
                   "spec ch4.md §5.3 (Fig 4-8(d)); thesis lines 3955-3957",
                   (Uncertain("distribution", "Gaussian assumed"),)),
    DisturbanceDef("5.5-experiment", "u_dist",
                   "u(k) = 0.2 sin(πt/4) fed into the steering motor (voltage)", "input_sine",
                   _frozen_map({"amplitude": 0.2, "omega": math.pi / 4, "units": "V"}),
                   "spec ch5-thm53.md §4.6; thesis lines 8560-8562"),
)


# ============================================================================================
# Figures
# ============================================================================================


@dataclass(frozen=True)
class FigureClaim:
    """What the thesis text says a figure shows (the figures themselves are not extractable)."""

    figure: str
    section: str
    caption: str
    claim: str
    numbers: Mapping[str, float]
    source: str
    uncertain: tuple[Uncertain, ...] = ()


_SPP = Uncertain("'steering performance percentage'",
                 "never defined in Ch. 5; Ch. 4 defines DPP as 'proportion of actual front wheel "
                 "angle to the reference front wheel angle' (line 2870)")

FIGURE_CLAIMS: tuple[FigureClaim, ...] = (
    FigureClaim("5-4", "5.3", "scenario 3 (gradual fault): estimation, tracking, constraints, "
                "self-aligning torque",
                "acceptable steering performance under the gradual fault",
                _frozen_map({"steering_performance_pct": 71.74}),
                "spec ch5-thm51.md §6.2; thesis line 5078", (_SPP,)),
    FigureClaim("5-5", "5.3", "The comparison of fault tolerant capability at different sample "
                "rates: (a) T = 0.001, (b) 0.01, (c) 0.1, (d) T = 1",
                "δ-MPC steering performance between 56.02 % and 80.90 %; q-MPC at T = 0.001 "
                "49.30 %; at slow sampling (T = 1) q-MPC is preferable; classic MPC without "
                "observer about 30 %",
                _frozen_map({"delta_min_pct": 56.02, "delta_max_pct": 80.90,
                             "q_T0.001_pct": 49.30, "classic_pct": 30.0}),
                "spec ch5-thm51.md §6.2; thesis lines 5123-5143",
                (_SPP, Uncertain("δ vs q gap", "δ-MPC and q-MPC with the same cost are the same "
                                               "QP in exact arithmetic (spec ch5-thm51.md §5.3); "
                                               "the cause of the gap is not stated"))),
    FigureClaim("5-9", "5.4", "scenario 3 (f3) at T = 0.01",
                "acceptable steering performance (84 %)",
                _frozen_map({"steering_performance_pct": 84.0}),
                "spec ch5-thm52.md §4.4; thesis line 6487", (_SPP,)),
    FigureClaim("5-12", "5.4", "The tracking error in varying prediction horizon and control "
                "horizon (SD under f3)",
                "Ny has the dominant effect on the SD; G̃ᵀΓ_yG̃ becomes ill-conditioned for "
                "large Ny; Ny = 20, Nu = 4 chosen",
                _frozen_map({"Ny": 20, "Nu": 4}),
                "spec ch5-thm52.md §4.4; thesis lines 6540-6558"),
    FigureClaim("5-13", "5.4", "The tracking performance against system uncertainties (w1, w2, "
                "f3, Ny = 20, Nu = 4)",
                "δ-MPC with feedback K gives smaller overshoot; the nominal δ-MPC oscillates "
                "(qualitative only)", _frozen_map({}),
                "spec ch5-thm52.md §4.4; thesis lines 6558-6572"),
    FigureClaim("5-14", "5.4", "The comparison of fault tolerant capability at different sample "
                "time: (a) T = 0.01, (b) 0.001, (c) 0.1",
                "δ-MPC steering performance between 70 % and 80 % at all T; q-MPC 'relatively "
                "acceptable' at T = 0.01 and about 46 % at T = 0.1 and 0.001; nominal MPC "
                "cannot accommodate the fault",
                _frozen_map({"delta_min_pct": 70.0, "delta_max_pct": 80.0, "q_pct": 46.0}),
                "spec ch5-thm52.md §4.4; thesis lines 6581-6605",
                (_SPP, Uncertain("fault", "not stated; probably f3"))),
    FigureClaim("5-20", "5.5", "The robustness against parameter variation of 5%, 15% and 25% "
                "((d): estimation at 25 %)",
                "minimax δ-MPC smoother, smaller settling time than shift-operator MPC; PD "
                "severely oscillatory; δ-MPC smallest MAE and SD (Table 5-3)", _frozen_map({}),
                "spec ch5-thm53.md §4.3; thesis lines 8395-8425"),
    FigureClaim("5-21", "5.5", "The comparison of fault tolerant capability at different "
                "sampling times: (a) T = 0.001, (b) T = 0.01 (loss of effectiveness)",
                "minimax δ-MPC steering performance between 70 % and 80 %; nominal MPC less "
                "than 45 %",
                _frozen_map({"delta_min_pct": 70.0, "delta_max_pct": 80.0,
                             "nominal_max_pct": 45.0}),
                "spec ch5-thm53.md §4.5; thesis lines 8495-8506", (_SPP,)),
    FigureClaim("4-8", "4.4", "Comparison between MPC-CPSO and SMPC-CPSO with modelling "
                "uncertainties and disturbances: (a)-(c) 5/15/25 % variation, (d) output "
                "disturbance",
                "with 25 % variation MPC oscillates seriously and SMPC does not; with the "
                "output disturbance MPC is unstable and SMPC is not", _frozen_map({}),
                "spec ch4.md §5.3; thesis lines 3932-3958"),
    FigureClaim("4-9", "4.4", "tracking error versus G and K_I",
                "error falls as G, K_I increase and levels off after G = 10, K_I = 20 "
                "(selected)", _frozen_map({"G": 10.0, "K_I": 20.0}),
                "spec ch4.md §5.3; thesis lines 3970-3977"),
)


# ============================================================================================
# Chapter 3 identification and metric definitions
# ============================================================================================

IDENTIFIED_PLANT: Mapping[str, Any] = _frozen_map({
    "J": (2.55, "kg·m²", "(3-7)"),
    "b": (12.80, "N·m·s/rad", "(3-7)"),
    "H": (86.0, "N·m/V", "(3-3), motor voltage→torque × steering ratio, 'slightly varying'"),
    "F_c": (2.8, "not printed (N·m presumed)", "(3-8), τ_f = F_c·sgn(δ̇_f)"),
    "omega_r": (5.1, "rad/s", "(3-6), measured resonant frequency"),
    "M_r": (2.49, "dB", "(3-6), measured resonant peak"),
    "chirp": ("0 to 5 Hz ('(32 rad/sec)') over 110 s, front wheels raised", "", "§3.6"),
    "front_wheel_limit": (45.0, "deg", "±45° (§3, §4.2)"),
    "hand_wheel_limit": (900.0, "deg", "±900° (§4.2)"),
    "source": "spec ch2-3.md §1.3, §1.5; thesis lines 1856-2015, 2047-2066",
})


@dataclass(frozen=True)
class MetricDef:
    """An error measure as the thesis defines it."""

    name: str
    formula: str
    where: str
    source: str


METRICS: tuple[MetricDef, ...] = (
    MetricDef("MAE", "(1/n) Σ_{i=1..n} |e_i|, e = reference − actual front-wheel angle",
              "Tables 4-1…4-7, 5-3", "spec ch4.md §5.1; ch5-thm53.md §4.3; (4-44), (5-132)"),
    MetricDef("SD (population)", "sqrt((1/n) Σ (e_i − μ)²), μ = (1/n) Σ e_i",
              "Ch. 4 tables, Fig 5-12", "spec ch4.md §5.1; ch5-thm52.md §4.4"),
    MetricDef("SD (sample)", "sqrt(Σ (e_i − ē)² / (n − 1))", "Table 5-3 (5-132)",
              "spec ch5-thm53.md §4.3(e); thesis lines 8388-8400"),
    MetricDef("RMSE", "root mean square error of front-wheel angle tracking; two readings: vs "
              "the floating-point run, or of the tracking error", "Tables 5-1, 5-2, 5-4",
              "spec ch5-thm52.md §5.3; thesis lines 5144-5148, 6606-6610"),
    MetricDef("DPP / steering performance %", "'proportion of actual front wheel angle to the "
              "reference front wheel angle' (formula not given)",
              "Tables 4-2, 4-3; Figs 5-4, 5-5, 5-9, 5-14, 5-21",
              "spec ch4.md §5.1; thesis line 2870"),
)
