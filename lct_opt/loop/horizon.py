"""Horizon functions: the simulation and the tuning objective with its checkpointed adjoint.

Owns the functions that get compiled for one loop structure and time grid. Must not compile
(that is :mod:`lct_opt.loop.compiled`) or run them.
"""

from __future__ import annotations

import casadi as ca

from lct_opt.loop.step import _symbols, block_function, block_length, step_expr
from lct_opt.loop.structure import C_NAMES, CI, MAT_NAMES, YI, LoopStructure
from lct_opt.model.plant import RAD2ARCSEC


def objective_block_function(structure: LoopStructure, dt: float, M: int) -> ca.Function:
    """M smoothed steps accumulating the window-weighted squared error.

    ``oblock(s, W[1xM], win[1xM], *mats, c) -> (s_next, sum_k win_k e_k^2)`` with e in
    arcsec; no per-step outputs, so the reverse sweep carries one scalar per block.
    """
    s = ca.SX.sym("s", structure.n_state)
    W = ca.SX.sym("W", 1, M)
    win = ca.SX.sym("win", 1, M)
    m = _symbols(structure)
    c = ca.SX.sym("c", len(C_NAMES))
    acc = ca.SX(0)
    sk = s
    every = structure.sampling.every
    for k in range(M):
        sk, yk = step_expr(structure, sk, W[k], m, c, dt, "smooth", tick=k % every == 0)
        e = (c[CI["r"]] - yk[YI["theta_A"]]) * RAD2ARCSEC
        acc += win[k] * e * e
    return ca.Function("lct_oblock", [s, W, win, *[m[n] for n in MAT_NAMES], c], [sk, acc])


def reverse_block_function(structure: LoopStructure, oblk: ca.Function) -> ca.Function:
    """The adjoint of one objective block, from its start state and the adjoint at its end.

    ``oblk`` is the block (:func:`objective_block_function`) of M steps.

    ``rblock(lam, s, W[Mx1], win[Mx1], *mats, c, abar) -> (lam_start, dJ/dc, vec(dJ/dK1))``
    where ``lam`` is dJ/d(state at the block's end), ``abar`` is dJ/d(the block's sum) and
    ``lam_start`` is dJ/d(state at its start). The block's forward values are recomputed
    inside from ``s`` (one block, not the horizon); derivatives with respect to the wind,
    the window and the plant matrices are not formed.
    """
    M = oblk.size2_in(1)
    n = structure.n_state
    s = ca.SX.sym("s", n)
    W = ca.SX.sym("W", M)
    win = ca.SX.sym("win", M)
    m = _symbols(structure)
    mats = [m[k] for k in MAT_NAMES]
    c = ca.SX.sym("c", len(C_NAMES))
    lam = ca.SX.sym("lam", n)
    abar = ca.SX.sym("abar")
    s_end, part = oblk(s, W.T, win.T, *mats, c)
    adj = oblk.reverse(1)(s, W.T, win.T, *mats, c, s_end, part, lam, abar)
    n_fixed = 3  # s, W, win
    return ca.Function(
        "lct_rblock",
        [lam, s, W, win, *mats, c, abar],
        [adj[0], adj[n_fixed + len(MAT_NAMES)], ca.vec(adj[n_fixed + MAT_NAMES.index("K1")])],
    )


def objective_horizon_function(structure: LoopStructure, dt: float, n_steps: int) -> ca.Function:
    """``lct_obj(s0, W, *mats, c, win) -> (J, dJ/dc, dJ/dK1)`` by a checkpointed adjoint.

    A forward sweep over the horizon's blocks keeps only each block's start state; a
    backward sweep (a mapaccum over the blocks in reverse order, the adjoint of the state
    accumulated) recomputes one block at a time from its start state and pulls the adjoint
    through it. Differentiating the horizon's mapaccum as a whole would instead recompute
    the forward pass at every level of CasADi's nested accumulation; this costs one forward
    sweep plus one block-wise reverse sweep (about 3 simulations in all).
    """
    M = block_length(n_steps, every=structure.sampling.every)
    nb = n_steps // M
    oblk = objective_block_function(structure, dt, M)
    forward = oblk.mapaccum("lct_ofwd", nb)
    backward = reverse_block_function(structure, oblk).mapaccum("lct_obwd", nb)
    s0 = ca.MX.sym("s0", structure.n_state)
    W = ca.MX.sym("W", 1, n_steps)
    mats = [ca.MX.sym(n, *oblk.size_in(3 + i)) for i, n in enumerate(MAT_NAMES)]
    c = ca.MX.sym("c", len(C_NAMES))
    win = ca.MX.sym("win", 1, n_steps)
    S, parts = forward(s0, W, win, *mats, c)
    total = ca.sum2(win)
    J = ca.sum2(parts) / total
    back = list(range(nb - 1, -1, -1))
    starts = ca.horzcat(s0, S[:, : nb - 1])[:, back]
    _, dc, dK1 = backward(
        ca.MX.zeros(structure.n_state, 1),
        starts,
        ca.reshape(W, M, nb)[:, back],
        ca.reshape(win, M, nb)[:, back],
        *mats,
        c,
        1.0 / total,
    )
    return ca.Function(
        "lct_obj",
        [s0, W, *mats, c, win],
        [J, ca.sum2(dc), ca.reshape(ca.sum2(dK1), 1, 3)],
        ["s0", "W", *MAT_NAMES, "c", "win"],
        ["J", "dJ_dc", "dJ_dK1"],
    )


def horizon_functions(structure: LoopStructure, dt: float, n_steps: int) -> list[ca.Function]:
    """The symbolic functions that get compiled for one loop structure and horizon.

    Returns
    -------
    list of casadi.Function
        ``lct_sim(s0, W[1xN], *mats, c) -> (Y[ny x N], s_N)`` with the exact switch, and
        ``lct_obj(s0, W, *mats, c, win[1xN]) -> (J, dJ/dc, dJ/dK1)`` with the smoothed
        switch, where J is the window-weighted mean square of e in arcsec^2 and both
        gradients come from one adjoint sweep (:func:`objective_horizon_function`).
    """
    M = block_length(n_steps, every=structure.sampling.every)
    blk = block_function(structure, dt, M)
    acc = blk.mapaccum("lct_acc", n_steps // M)
    s0 = ca.MX.sym("s0", structure.n_state)
    W = ca.MX.sym("W", 1, n_steps)
    mats = [ca.MX.sym(n, *blk.size_in(2 + i)) for i, n in enumerate(MAT_NAMES)]
    c = ca.MX.sym("c", len(C_NAMES))
    S, Y = acc(s0, W, *mats, c)
    sim = ca.Function(
        "lct_sim", [s0, W, *mats, c], [Y, S[:, -1]], ["s0", "W", *MAT_NAMES, "c"], ["Y", "s_end"]
    )
    obj = objective_horizon_function(structure, dt, n_steps)
    return [sim, obj]
