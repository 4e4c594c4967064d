"""C source of the batched loop kernel: the symbolic step emitted lane by lane, with scores.

Owns the translation of the exact step (:func:`lct_opt.loop.step.step_expr`) into a C
function that advances several runs at once (struct-of-arrays state, one lane per run) and
scores them as it goes. Must not compile, load or call the code (that is
:mod:`lct_opt.loop.batch`), and must not change the arithmetic: every operation of the step
is emitted as CasADi's own code generator emits it, in the same order, so a lane computes
what the reference horizon function computes, bit for bit (no contraction, no reassociation).

The kernel's C signature::

    int NAME(long n_chunks, long N, long k0, long k1, const double *P, const double *s0,
             const double *W, double *EW, double *SC, double *Y, double *S_end,
             double bound_deg, double band_deg)

* ``P``: the loop's numbers, the matrices of :data:`MAT_NAMES` (column-major) then ``c``;
* ``s0``: the initial state (n_state), the same for every lane;
* ``W``: the torque, ``[chunk][k][lane]`` (N m);
* ``EW``: the error over the window ``k0 <= k < k1``, ``[chunk][k - k0][lane]`` (arcsec);
* ``SC``: per lane, the :data:`SCORE_NAMES` (``[chunk][score][lane]``);
* ``Y``: NULL, or the traces ``[chunk][k][output][lane]`` of :data:`Y_NAMES`;
* ``S_end``: the final state ``[chunk][state][lane]``;
* ``bound_deg``: the divergence bound on |e| (deg); ``band_deg``: delta_h + hysteresis (deg).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from lct_opt.loop.step import _symbols, step_expr
from lct_opt.loop.structure import C_NAMES, CI, MAT_NAMES, Y_NAMES, YI, LoopStructure
from lct_opt.model.plant import RAD2DEG

SCORE_NAMES = ("n_sat", "peak_u", "k_switch", "k_bad", "k_started", "k_after")
"""Per-lane scores the kernel keeps: saturated samples in the window (count), max |u_c| in
the window (V), the first step with fine tracking, the first step with a non-finite output
or |e| over the bound, the first step where tracking started (fine tracking with a switch,
else an unsaturated command), and the first step after that with a saturated command or
(with a switch) |e| outside delta_h + hysteresis. Steps are -1 when the event never came."""
SI = {n: i for i, n in enumerate(SCORE_NAMES)}

LANE_LOOP_MARK = "/* lanes */"
"""Ends the line of every lane loop, so that gcc's vectorisation report can be read for them."""

_BINARY = {
    ca.OP_ADD: "({0}+{1})",
    ca.OP_SUB: "({0}-{1})",
    ca.OP_MUL: "({0}*{1})",
    ca.OP_DIV: "({0}/{1})",
    ca.OP_LT: "({0}<{1})",
    ca.OP_LE: "({0}<={1})",
    ca.OP_EQ: "({0}=={1})",
    ca.OP_NE: "({0}!={1})",
    ca.OP_AND: "({0}&&{1})",
    ca.OP_OR: "({0}||{1})",
    ca.OP_IF_ELSE_ZERO: "({0}?{1}:0)",
    ca.OP_FMIN: "lct_fmin({0},{1})",
    ca.OP_FMAX: "lct_fmax({0},{1})",
    ca.OP_POW: "pow({0},{1})",
}
"""Binary operations as CasADi's code generator writes them (fmin and fmax by the inline
helpers below, which the vectoriser can if-convert; they return what C99's do)."""

_UNARY = {
    ca.OP_ASSIGN: "{0}",
    ca.OP_NEG: "(-{0})",
    ca.OP_EXP: "exp({0})",
    ca.OP_LOG: "log({0})",
    ca.OP_SQRT: "sqrt({0})",
    ca.OP_SQ: "({0}*{0})",
    ca.OP_TWICE: "(2.*{0})",
    ca.OP_INV: "(1./{0})",
    ca.OP_FABS: "fabs({0})",
    ca.OP_FLOOR: "floor({0})",
    ca.OP_CEIL: "ceil({0})",
    ca.OP_NOT: "(!{0})",
    ca.OP_SIN: "sin({0})",
    ca.OP_COS: "cos({0})",
    ca.OP_TANH: "tanh({0})",
}

_HELPERS = """#include <math.h>
#include <stddef.h>
/* C99 fmin/fmax (a NaN argument yields the other), written so that they if-convert. */
static inline double lct_fmin(double x, double y) {
  const double t = (x < y) ? x : y;
  return (y != y) ? x : t;
}
static inline double lct_fmax(double x, double y) {
  const double t = (x > y) ? x : y;
  return (y != y) ? x : t;
}
"""


def _literal(v: float) -> str:
    """A C double literal that reads back as ``v`` exactly."""
    if v != v or v in (float("inf"), float("-inf")):
        return {"nan": "NAN", "inf": "INFINITY", "-inf": "(-INFINITY)"}[repr(v)]
    text = repr(float(v))
    return text if ("." in text or "e" in text) else text + "."


@dataclass
class _Body:
    """One step function's code: loop-invariant lines, per-lane lines, output names."""

    prologue: list[str]
    lines: list[str]
    states_read: set[int]
    s_next: list[str]
    y: list[str]


def _offsets(f: ca.Function) -> list[int]:
    """Offset in ``P`` of each input of the step function after (s, Td)."""
    offs, o = [], 0
    for i in range(2, f.n_in()):
        offs.append(o)
        o += f.nnz_in(i)
    return offs


def _emit_body(f: ca.Function, tag: str) -> _Body:
    """Walk the SX algorithm of ``f(s, Td, *params) -> (s_next, y)`` in order.

    Values that depend only on parameters and constants are emitted once, before the time
    loop (``prologue``); the rest per lane and step. Every instruction gets its own name, so
    moving it out of the loop changes nothing it computes.
    """
    offs = _offsets(f)
    cur: dict[int, tuple[str, bool]] = {}  # work slot -> (name, invariant)
    pro: list[str] = []
    body: list[str] = []
    read: set[int] = set()
    outs: dict[tuple[int, int], str] = {}
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        ins = f.instruction_input(k)
        res = f.instruction_output(k)
        if op == ca.OP_OUTPUT:
            outs[(res[0], res[1])] = cur[ins[0]][0]
            continue
        name = f"{tag}{k}"
        if op == ca.OP_INPUT:
            i, nz = ins
            if i == 0:
                read.add(nz)
                expr, inv = f"s_{nz}", False
            elif i == 1:
                expr, inv = "td", False
            else:
                expr, inv = f"P[{offs[i - 2] + nz}]", True
        elif op == ca.OP_CONST:
            expr, inv = _literal(float(f.instruction_constant(k))), True
        elif op in _BINARY:
            (a, ia), (b, ib) = cur[ins[0]], cur[ins[1]]
            expr, inv = _BINARY[op].format(a, b), ia and ib
        elif op in _UNARY:
            a, ia = cur[ins[0]]
            expr, inv = _UNARY[op].format(a), ia
        else:
            raise NotImplementedError(f"operation {op} in the loop step has no C translation")
        (pro if inv else body).append(f"const double {name} = {expr};")
        cur[res[0]] = (name, inv)
    n_s, n_y = f.nnz_out(0), f.nnz_out(1)
    return _Body(
        pro,
        body,
        read,
        [outs[(0, j)] for j in range(n_s)],
        [outs[(1, j)] for j in range(n_y)],
    )


def _step_function(structure: LoopStructure, dt: float, tick: bool) -> ca.Function:
    s = ca.SX.sym("s", structure.n_state)
    Td = ca.SX.sym("Td")
    m = _symbols(structure)
    c = ca.SX.sym("c", len(C_NAMES))
    s_next, y = step_expr(structure, s, Td, m, c, dt, "exact", tick=tick)
    return ca.Function("lct_step", [s, Td, *[m[n] for n in MAT_NAMES], c], [s_next, y])


def _scoring(b: _Body, csp: bool, r_index: str) -> list[str]:
    """Per-lane scoring of one step: window error, saturation, events (see SCORE_NAMES)."""
    y = {n: b.y[YI[n]] for n in Y_NAMES}
    fin = " + ".join(f"{v}*0.0" for v in b.y)
    started = f"({y['fine']} > 0.5)" if csp else f"(!({y['sat']} > 0.5))"
    out = "(fabs(e_deg) > band_deg) ? 1.0 : 0.0" if csp else "0.0"
    sc = {n: f"SC[{SI[n]}*LANES+l]" for n in SCORE_NAMES}
    return [
        f"const double e_deg = ({r_index} - {y['theta_A']}) * {_literal(RAD2DEG)};",
        "ew[l] = e_deg * 3600.0;",
        f"const double satd = ({y['sat']} > 0.5) ? 1.0 : 0.0;",
        f"{sc['n_sat']} = {sc['n_sat']} + win * satd;",
        f"const double au = win * fabs({y['u_c']});",
        f"{sc['peak_u']} = (au > {sc['peak_u']}) ? au : {sc['peak_u']};",
        f"{sc['k_switch']} = (({sc['k_switch']} < 0.0) & ({y['fine']} > 0.5)) ? kd : "
        f"{sc['k_switch']};",
        f"const double chk = {fin};",
        "const double badd = ((chk == 0.0) ? 0.0 : 1.0) + ((fabs(e_deg) > bound_deg) ? 1.0 : 0.0);",
        f"{sc['k_bad']} = (({sc['k_bad']} < 0.0) & (badd > 0.5)) ? kd : {sc['k_bad']};",
        f"const double outd = {out};",
        f"{sc['k_after']} = (({sc['k_after']} < 0.0) & ({sc['k_started']} >= 0.0) & "
        f"((satd + outd) > 0.5)) ? kd : {sc['k_after']};",
        f"{sc['k_started']} = (({sc['k_started']} < 0.0) & {started}) ? kd : {sc['k_started']};",
        *(f"yk[{i}*LANES+l] = {v};" for i, v in enumerate(b.y)),
    ]


def _lane_loop(b: _Body, csp: bool, r_index: str) -> list[str]:
    """One step of every lane: load the state, the step, the scores, store the state."""
    loads = [f"const double s_{j} = S[{j}*LANES+l];" for j in sorted(b.states_read)]
    stores = [f"S[{j}*LANES+l] = {v};" for j, v in enumerate(b.s_next)]
    inner = [
        "const double td = Wk[l];",
        *loads,
        *b.lines,
        *_scoring(b, csp, r_index),
        *stores,
    ]
    return [f"for (int l = 0; l < LANES; ++l) {{ {LANE_LOOP_MARK}", *_indent(inner), "}"]


def kernel_source(structure: LoopStructure, dt: float, lanes: tuple[int, ...]) -> str:
    """C source of the batched kernel, one function ``lct_batch_<L>`` per lane count L.

    Parameters
    ----------
    structure : LoopStructure
    dt : float
        Plant step, s (part of the step's constants).
    lanes : tuple of int
        Lane counts to emit (1 is the scalar fallback).
    """
    every = structure.sampling.every
    tick = _emit_body(_step_function(structure, dt, True), "t")
    hold = _emit_body(_step_function(structure, dt, False), "h") if every > 1 else None
    n_s, n_y, n_sc = structure.n_state, len(Y_NAMES), len(SCORE_NAMES)
    r_index = "r_ref"
    r_load = f"const double r_ref = P[{sum(_sizes(structure)) + CI['r']}];"
    parts = [_HELPERS]
    for L in lanes:
        loops = ["if (k % EVERY == 0) {", *_indent(_lane_loop(tick, structure.csp, r_index))]
        if hold is not None:
            loops += ["} else {", *_indent(_lane_loop(hold, structure.csp, r_index))]
        loops.append("}")
        pro = [r_load, *tick.prologue, *(hold.prologue if hold is not None else [])]
        parts.append(_function_text(L, every, n_s, n_y, n_sc, pro, loops))
    return "\n".join(parts)


def _sizes(structure: LoopStructure) -> list[int]:
    m = _symbols(structure)
    return [m[n].numel() for n in MAT_NAMES]


def _indent(lines: list[str], by: str = "  ") -> list[str]:
    return [by + x for x in lines]


def _function_text(
    L: int, every: int, n_s: int, n_y: int, n_sc: int, pro: list[str], loops: list[str]
) -> str:
    # n_sat and peak_u start at 0, the event steps at -1 (SCORE_NAMES' order)
    init_sc = "for (int q = 0; q < NSC*LANES; ++q) SC[q] = (q / LANES) < 2 ? 0.0 : -1.0;"
    body = [
        f"#define LANES {L}",
        f"#define EVERY {every}",
        f"#define NS {n_s}",
        f"#define NY {n_y}",
        f"#define NSC {n_sc}",
        f"int lct_batch_{L}(long n_chunks, long N, long k0, long k1,",
        "    const double *restrict P, const double *restrict s0, const double *restrict W,",
        "    double *restrict EW, double *restrict SCO, double *restrict Y,",
        "    double *restrict S_end, double bound_deg, double band_deg) {",
        *_indent(pro),
        "  double S[NS*LANES], SC[NSC*LANES], ydummy[NY*LANES], ewdummy[LANES];",
        "  for (long ch = 0; ch < n_chunks; ++ch) {",
        "    for (int j = 0; j < NS; ++j) for (int l = 0; l < LANES; ++l) S[j*LANES+l] = s0[j];",
        "    " + init_sc,
        "    const double *Wc = W + ch*N*LANES;",
        "    double *EWc = EW + ch*(k1-k0)*LANES;",
        "    for (long k = 0; k < N; ++k) {",
        "      const double *restrict Wk = Wc + k*LANES;",
        "      const int inw = (k >= k0) & (k < k1);",
        "      const double win = inw ? 1.0 : 0.0;",
        "      const double kd = (double)k;",
        "      double *restrict ew = inw ? EWc + (k-k0)*LANES : ewdummy;",
        "      double *restrict yk = Y ? Y + ((ch*N + k)*NY)*LANES : ydummy;",
        *_indent(loops, "      "),
        "    }",
        "    for (int q = 0; q < NSC*LANES; ++q) SCO[ch*NSC*LANES + q] = SC[q];",
        "    for (int q = 0; q < NS*LANES; ++q) S_end[ch*NS*LANES + q] = S[q];",
        "  }",
        "  return 0;",
        "}",
        "#undef LANES",
        "#undef EVERY",
        "#undef NS",
        "#undef NY",
        "#undef NSC",
    ]
    return "\n".join(body) + "\n"
