"""The linear phase as a modal recursion: a measured prototype (not used by the simulator).

After the switch, while nothing saturates, the loop is linear: ``s_{k+1} = A s_k + b T_k + c``.
This module builds that map from the simulator's own step (the ``"linear"`` variant: fine
tracking held, saturation off), finds how far it can be block-diagonalised with a bounded
condition number, and runs the fastest form there is, the fully diagonal real modal
recursion (2x2 rotation blocks for complex pairs), in C across seeds, with the saturation
and band checks that would hand a run back to the nonlinear kernel. The benchmark times it
against the nonlinear kernel over the same steps and compares the window RMS.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.linalg

from lct_opt.loop.compiled import compile_source
from lct_opt.loop.inputs import LoopInputs
from lct_opt.loop.step import step_function
from lct_opt.loop.structure import CI, YI, LoopStructure
from lct_opt.model.plant import RAD2DEG

LANES = 4


@dataclass(frozen=True)
class LinearLoop:
    """The affine fine-tracking loop on its active states ``idx``.

    ``x_{k+1} = A x_k + b T_k + c``; ``theta_k = th x_k + th0``; ``u_k = cu x_k + u0``.
    """

    idx: list[int]
    A: np.ndarray
    b: np.ndarray
    c: np.ndarray
    th: np.ndarray
    th0: float
    cu: np.ndarray
    u0: float


def linear_loop(structure: LoopStructure, inputs: LoopInputs, dt: float) -> LinearLoop:
    """The loop's affine map, from the simulator's ``"linear"`` step (exact derivatives)."""
    f = step_function(structure, dt, "linear")
    s = ca.SX.sym("s", structure.n_state)
    T = ca.SX.sym("T")
    sn, y = f(s, T, *inputs.args())
    F = ca.Function(
        "lin", [s, T], [ca.jacobian(sn, s), ca.jacobian(sn, T), sn, ca.jacobian(y, s), y]
    )
    A, b, c, Jy, y0 = (np.array(v) for v in F(np.zeros(structure.n_state), 0.0))
    idx = structure.active_states(sampling=True)
    sub = np.ix_(idx, idx)
    return LinearLoop(
        idx,
        A[sub],
        b[idx, 0],
        c[idx, 0],
        Jy[YI["theta_A"], idx],
        float(y0[YI["theta_A"], 0]),
        Jy[YI["u_c"], idx],
        float(y0[YI["u_c"], 0]),
    )


def block_sizes(A: np.ndarray, bound: float) -> tuple[list[int], float]:
    """Block sizes of a real block-diagonal form ``W^-1 A W`` with ``cond(W) <= bound``.

    Starts from one cluster per real eigenvalue or complex pair and, while the basis of
    their invariant subspaces (each from a reordered real Schur form) is worse conditioned
    than ``bound``, merges the two clusters whose subspaces are closest (smallest singular
    value of the pair's bases). Returns the sizes and the basis's condition number.
    """
    lam = np.linalg.eigvals(A)
    clusters: list[list[int]] = []
    used: set[int] = set()
    for i in np.argsort(-np.abs(lam)):
        if i in used:
            continue
        grp = [int(i)]
        used.add(int(i))
        if lam[i].imag != 0:
            j = min(
                (j for j in range(lam.size) if j not in used),
                key=lambda j: abs(lam[j] - lam[i].conj()),
            )
            grp.append(j)
            used.add(j)
        clusters.append(grp)
    while True:
        cols = [_invariant_basis(A, lam, grp) for grp in clusters]
        cond = float(np.linalg.cond(np.hstack(cols)))
        if cond <= bound or len(clusters) == 1:
            return [len(g) for g in clusters], cond
        pairs = [
            (np.linalg.svd(np.hstack([cols[a], cols[b]]), compute_uv=False)[-1], a, b)
            for a in range(len(clusters))
            for b in range(a + 1, len(clusters))
        ]
        _, a, b = min(pairs)
        clusters[a] = clusters[a] + clusters[b]
        del clusters[b]


def _invariant_basis(A: np.ndarray, lam: np.ndarray, grp: list[int]) -> np.ndarray:
    pts, others = lam[grp], np.delete(lam, grp)

    def select(re: float, im: float) -> bool:
        z = re + 1j * im
        return bool(others.size == 0 or np.min(np.abs(pts - z)) < np.min(np.abs(others - z)))

    _, Q, k = scipy.linalg.schur(A, output="real", sort=select)
    return Q[:, :k]


@dataclass(frozen=True)
class Modal:
    """The diagonal real modal form: ``z = W^-1 x``, blocks of size 1 or 2 in ``kinds``."""

    W: np.ndarray
    kinds: list[int]
    M: np.ndarray
    g: np.ndarray
    h: np.ndarray
    th: np.ndarray
    cu: np.ndarray
    cond: float


def modal_form(loop: LinearLoop) -> Modal:
    """The fully diagonal real modal form (whatever its conditioning)."""
    lam, V = np.linalg.eig(loop.A)
    cols, kinds, done = [], [], set()
    for i in range(lam.size):
        if i in done:
            continue
        if lam[i].imag == 0:
            cols.append(V[:, i].real[:, None])
            kinds.append(1)
            done.add(i)
        else:
            j = min(
                (j for j in range(lam.size) if j not in done and j != i),
                key=lambda j: abs(lam[j] - lam[i].conj()),
            )
            cols.append(np.column_stack([V[:, i].real, V[:, i].imag]))
            kinds.append(2)
            done.update((i, j))
    W = np.hstack(cols)
    Wi = np.linalg.inv(W)
    return Modal(
        W,
        kinds,
        Wi @ loop.A @ W,
        Wi @ loop.b,
        Wi @ loop.c,
        loop.th @ W,
        loop.cu @ W,
        float(np.linalg.cond(W)),
    )


def _modal_source(m: Modal) -> str:
    n = m.W.shape[0]
    lines = [
        "#include <math.h>",
        f"#define L {LANES}",
        f"#define NZ {n}",
        "int lct_modal(long nch, long N, long k0, long k1, const double *M, const double *g,",
        "    const double *h, const double *th, double th0, const double *cu, double u0,",
        "    double r, double U, double band, const double *Z0, const double *W, double *out) {",
        "  for (long ch = 0; ch < nch; ++ch) {",
        "    double z[NZ][L], acc[L], first[L];",
        "    for (int i = 0; i < NZ; ++i) for (int l = 0; l < L; ++l) z[i][l] = Z0[(ch*NZ+i)*L+l];",
        "    for (int l = 0; l < L; ++l) { acc[l] = 0.0; first[l] = -1.0; }",
        "    for (long k = 0; k < N; ++k) {",
        "      const double *Tk = W + (ch*N + k)*L;",
        "      const double win = (k >= k0 && k < k1) ? 1.0 : 0.0;",
        "      const double kd = (double)k;",
        "      for (int l = 0; l < L; ++l) {",
        "        double t = th0, u = u0;",
        *(f"        t = t + th[{i}]*z[{i}][l]; u = u + cu[{i}]*z[{i}][l];" for i in range(n)),
        f"        const double e = (r - t) * {RAD2DEG!r};",
        "        acc[l] = acc[l] + win * (e * 3600.0) * (e * 3600.0);",
        "        const double bad = ((fabs(u) > U) ? 1.0 : 0.0) + ((fabs(e) > band) ? 1.0 : 0.0);",
        "        first[l] = ((first[l] < 0.0) & (bad > 0.5)) ? kd : first[l];",
    ]
    i = 0
    for kind in m.kinds:
        if kind == 1:
            lines.append(
                f"        const double n{i} = M[{i * n + i}]*z[{i}][l] + g[{i}]*Tk[l] + h[{i}];"
            )
        else:
            j = i + 1
            lines.append(
                f"        const double n{i} = M[{i * n + i}]*z[{i}][l] + M[{i * n + j}]*z[{j}][l]"
                f" + g[{i}]*Tk[l] + h[{i}];"
            )
            lines.append(
                f"        const double n{j} = M[{j * n + i}]*z[{i}][l] + M[{j * n + j}]*z[{j}][l]"
                f" + g[{j}]*Tk[l] + h[{j}];"
            )
        i += kind
    lines += [f"        z[{k}][l] = n{k};" for k in range(n)]
    lines += [
        "      }",
        "    }",
        "    for (int l = 0; l < L; ++l) {",
        "      out[(ch*2)*L+l] = acc[l]; out[(ch*2+1)*L+l] = first[l];",
        "    }",
        "  }",
        "  return 0;",
        "}",
    ]
    return "\n".join(lines) + "\n"


class ModalKernel:
    """The compiled diagonal modal recursion of one loop, four seeds per vector."""

    def __init__(self, structure: LoopStructure, inputs: LoopInputs, dt: float) -> None:
        self.loop = linear_loop(structure, inputs, dt)
        self.modal = modal_form(self.loop)
        src = _modal_source(self.modal)
        import hashlib

        built = compile_source(
            "bench-modal|" + hashlib.sha256(src.encode()).hexdigest(), lambda: src
        )
        if built is None:
            raise RuntimeError("no C compiler")
        self._fn = ctypes.CDLL(str(built.so)).lct_modal
        c = inputs.c
        self.r, self.U = float(c[CI["r"]]), float(c[CI["U_COM"]])
        self.band = float(c[CI["delta_h"]] + c[CI["hysteresis"]])

    def run(
        self, x0: np.ndarray, T: np.ndarray, window: tuple[int, int]
    ) -> tuple[np.ndarray, np.ndarray]:
        """From loop states ``x0`` (R, n_state) over torque ``T`` (R, N): the window's sum of
        e^2 (arcsec^2) and the first step that would hand back (-1: none), per run."""
        R, N = T.shape
        m = self.modal
        z = np.linalg.solve(m.W, x0[:, self.loop.idx].T).T  # (R, n)
        nch = R // LANES
        Z0 = np.ascontiguousarray(z[: nch * LANES].reshape(nch, LANES, -1).transpose(0, 2, 1))
        Wl = np.ascontiguousarray(T[: nch * LANES].reshape(nch, LANES, N).transpose(0, 2, 1))
        out = np.empty((nch, 2, LANES))
        p = lambda a: ctypes.c_void_p(a.ctypes.data)  # noqa: E731
        M, g, h = (np.ascontiguousarray(a) for a in (m.M, m.g, m.h))
        th, cu = np.ascontiguousarray(m.th), np.ascontiguousarray(m.cu)
        self._fn(
            ctypes.c_long(nch), ctypes.c_long(N),
            ctypes.c_long(window[0]), ctypes.c_long(window[1]),
            p(M), p(g), p(h), p(th), ctypes.c_double(self.loop.th0), p(cu),
            ctypes.c_double(self.loop.u0), ctypes.c_double(self.r), ctypes.c_double(self.U),
            ctypes.c_double(self.band), p(Z0), p(Wl), p(out),
        )  # fmt: skip
        sums = out[:, 0].reshape(-1)
        first = out[:, 1].reshape(-1)
        return sums, first
