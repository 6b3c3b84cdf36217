"""Fixed-point core: fxpmath-compatible quantiser, Q formats and a bit-true integer evaluator.

Quantiser (thesis §5.4 word-length protocol)
----------------------------------------------------------------
``quantize(x, word, frac, signed, rounding, overflow)`` returns the represented values of
x in two's complement Q(word, frac), with fxpmath's semantics (fxpmath 0.4.10
``Fxp.set_val``): raw = R(x · 2^frac) with R one of

    trunc, fix : toward zero          floor : toward −∞          ceil : toward +∞
    around     : to nearest, ties to even (numpy ``around``)

then overflow ``saturate`` (clip raw to [−2^(w−1), 2^(w−1)−1], or [0, 2^w−1] unsigned) or
``wrap`` (raw mod 2^w into the same range); value = raw · 2^−frac.  Valid formats: 2 ≤ word ≤ 64
(unsigned ≤ 63), −256 ≤ frac ≤ word.  Known fxpmath deviations we do *not* copy: at word = 64
fxpmath takes an object path that skips rounding (always truncates), and it does the same for a
whole array as soon as one element has |x| ≥ 2^64; with ``wrap`` it mangles values with
|x·2^frac| ≥ 2^63.  NaN is refused; ±inf saturates (refused with ``wrap``).

``QFormat.for_range(max_abs, word)`` is the per-matrix scaling of the protocol: integer bits
I = ⌊log₂ max_abs⌋ + 1 + 1 (sign), at least ``min_int_bits`` (default 1: the sign), and
frac = word − I.  This equals the protocol's I = max(0, ⌈log₂ max|v|⌉) + 1 except at exact powers of
two, where one more integer bit is taken so that the extreme value is representable.

Integer evaluator: the arithmetic contract (what the fixed-point C emitter must replicate)
------------------------------------------------------------------------------------------
All integers are held in int64 and every bound below is verified when the plan is built
(:class:`Int64OverflowRisk` otherwise): products and matrix-row sums stay below 2^62, every other
intermediate value (accumulator sums, shifted values, state + increment) below 2^63.
Notation: a value with Q format (W, F) is the integer v meaning v · 2^−F.

``floor_shift(v, k)`` (k ≥ 0) is ⌊v / 2^k⌋ (an arithmetic right shift; in C write
``v >= 0 ? v >> k : ~(~v >> k)`` to avoid implementation-defined shifts of negative values);
``round_shift(v, k, mode)`` rounds v / 2^k with the configured mode (floor as above; ceil =
−⌊−v/2^k⌋; trunc/fix = toward zero; around = nearest, ties to even); for k < 0 both are the exact
left shift v · 2^−k.  ``fit(v, W)`` brings v into [−2^(W−1), 2^(W−1)−1]: saturate (clip) or wrap
(two's complement modulo 2^W), per ``overflow``; every out-of-range event is counted.

Constants.  ``coef_scaling = "matrix"`` (default, the thesis protocol): every coefficient
matrix, bias, schedule and Integrate T is quantised on its own with ``QFormat.for_range(max|M|,
W)`` (W = ``word``), rounding mode of the config, saturate.  ``coef_scaling = "element"`` (block
floating point, for the C targets): every non-zero coefficient m of a term *outside* a Loop gets
the normalised total fraction F = W − (⌊log₂|m|⌋ + 2) (for_range's integer bits from |m| alone,
no ``min_int_bits`` floor, so F may exceed W: small entries keep W significant bits); the
entries of one term sharing one F form one block, and the term is planned as one sub-term per
block (same input, the other entries 0: exact), in the order of increasing F; Integrate T is
one such element; a term inside a Loop body and a schedule get one normalised F from their
max |M|; biases stay per matrix.  A block is stored as raw W-bit integers in the valid format
Q(W, min(F, W)) with a *block exponent* e = F − min(F, W) ≥ 0 (``TermPlan.coef_exp``,
``IntegratePlan.T_exp``; 0 for "matrix"): value = raw · 2^−(frac + e), and every shift below
uses the total frac + e.  Clamp bounds are quantised into the format of the Clamp's output,
rounded inward (lower bound ceil, upper bound floor, whatever the config's rounding) so a
clamped value never exceeds the float limit (±inf → the format's extremes).

Signals.  Every signal has a format Q(Ws, Fs) from its range m: ``for_range(m · 2^margin_bits,
Ws)``, Ws = ``state_word`` for states, ``signal_word`` for inputs and temporaries, except that
the program's inputs and outputs take ``io_word`` when it is given (e.g. 16-bit I/O words with
32-bit internal signals).

Affine ``out = Σ_i M_i x_i + b`` (accumulator Q(Wa, Fa), Wa = ``acc_word``):
  1. int64 budget: if max_row Σ_j |M_ij| · 2^(Wx−1) ≥ 2^62 (only when W + Wx ≳ 62), bits are
     dropped one at a time from the wider factor until it holds: from the coefficients at plan
     time (re-quantised, frac − 1, config rounding; the plan holds the reduced integers and
     format) or from the operand at run time, x'_i = floor_shift(x_i, d_i) (``pre_shift``);
     so 64-bit configurations multiply two ~31-bit factors, like a 32×32→64 MAC;
  2. product p_i = M_i x'_i: exact integer matrix–vector product (frac Fm_i + Fx_i − d_i,
     Fm_i the coefficients' total fraction bits frac + e, e the block exponent);
     a schedule term is β_k · x'_i elementwise;
  3. alignment a_i = floor_shift(p_i, Fm_i + Fx_i − d_i − Fa) (products enter the accumulator
     truncated to its LSB, like a DSP keeping the high part of a product);
  4. acc = fit(Σ_i a_i + b_a, Wa), b_a = round_shift(b_int, Fb − Fa, mode) (counted: acc_overflow);
     Fa = Wa − I_a with I_a from the worst-case bound B = max_row Σ_i Σ_j |M_ij| X_j + |b|,
     X_j = 2^(Wx−1−Fx) the largest magnitude of x's format: the accumulator cannot overflow
     while its operands are in range; then, when Fa exceeds the finest operand fraction
     F* = max(max_i(Fm_i + Fx_i − d_i), Fb), Fa and Wa are both lowered by
     Fa − max(F*, min(Fa, Fout)) bits (the dropped bits would always be 0: same value range,
     same results, smaller alignment shifts in C);
  5. store out = fit(round_shift(acc, Fa − Fout, mode), Wout) (counted: store_overflow); when
     Fa < Fout the left shift is done after saturating/wrapping acc to the Wout − (Fout − Fa)
     bit range, which equals fitting the exact shifted value (and cannot overflow int64).
Clamp ``out = min(max(inp, lo), hi)``: v = fit(round_shift(inp, Fin − Fout, mode), Wout)
  (store_overflow), then min/max with the integer bounds (counted: clamp_active).
Assign ``out ← inp``: v = fit(round_shift(inp, Fin − Fout, mode), Wout) (store_overflow).
Mul ``out = a ⊙ b`` (two signals): pre-shifts keeping the product below 2^62, the exact
  product, then the store of Affine's step 5 (:mod:`codegen.fixed_mul`).
Step ``out = (inp ≥ t)``: inp_raw ≥ ⌈t·2^Fin⌉ (the threshold rounded up into inp's format at
  plan time: the exact test of the represented value, 1 at equality), out_raw = 2^Fout or 0
  (:mod:`codegen.fixed_step`).
Integrate ``s ← s + T·r``: r' = floor_shift(r, d) (T_int and d as in step 1);
  inc = round_shift(T_int · r', Ft + Fr − d − Fs, mode) (Ft: T's total fraction bits);
  counted ``underflow`` per element where inc = 0 but r ≠ 0; s = fit(s + inc, Ws) (store_overflow).
Inputs and float→fixed boundaries: quantize into the signal's format (mode of the config,
  saturate/wrap; counted: input_overflow).  Fixed→float boundaries: v · 2^−F (exact below 2^53).

Mixed precision: ``quantize_groups`` selects which op groups run in integers; the other ops run
in float64.  A signal written by both kinds of ops is refused (FixedPointError).
"""


from __future__ import annotations

# the public facade: every name is listed once, in its home module's __all__
from . import fixed_core, fixed_eval, fixed_explicit, fixed_mul, fixed_plan, fixed_step
from .fixed_core import *  # noqa: F403
from .fixed_eval import *  # noqa: F403
from .fixed_explicit import *  # noqa: F403
from .fixed_mul import *  # noqa: F403
from .fixed_plan import *  # noqa: F403
from .fixed_step import *  # noqa: F403

__all__ = [*fixed_core.__all__, *fixed_plan.__all__, *fixed_explicit.__all__,
           *fixed_mul.__all__, *fixed_step.__all__, *fixed_eval.__all__]
