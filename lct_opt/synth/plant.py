"""The mixed-sensitivity generalized plant: weights around the 7-state plant, shifted and scaled.

Owns the interconnection z1 = W1 e, z2 = W2 u, z3 = W3 y, e = r - y, the integrator shift
and the (exactly undone) scalings. Must not solve a synthesis problem.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from lct_opt.io.errors import ConfigError, SynthesisError
from lct_opt.model.params import load_model
from lct_opt.model.plant import RAD2DEG, PlantModel, build_plant
from lct_opt.synth.weights import HinfWeights

STATE_SCALINGS = ("system", "state", "none")

ControllerMatrices = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""A controller's (A_K, B_K, C_K, D_K), shapes (n, n), (n, ny), (nu, n), (nu, ny)."""


@dataclass(frozen=True)
class PlantOptions:
    """How the generalized plant is built.

    Attributes
    ----------
    integrator_shift : float
        Eigenvalue given to the plant's free integrator for the design, rad/s. The shift is the
        rank-one modal update A + sigma v w^T (v, w the right and left eigenvectors of the zero
        eigenvalue, w^T v = 1), which moves only that pole. Must be < 0 for SB10AD's
        j-omega-axis rank condition; 0 keeps the integrator (and fails that condition).
    state_scaling : str
        ``"system"``: diagonal balancing (LAPACK gebal, no permutation) of the square-padded
        system matrix [[A, B], [C, D]], of which only the state scales are applied;
        ``"state"``: diagonal balancing of A alone; ``"none"``. A state similarity leaves every
        transfer function unchanged.
    control_scale : float
        Scale s_u of the control input, u = s_u u_s (V per design unit). Undone in the
        controller, so it changes conditioning only.
    measurement_scale : float
        Scale s_e of the measurement, e = s_e e_s (deg per design unit). Undone likewise.
    """

    integrator_shift: float = -1e-3
    state_scaling: str = "system"
    control_scale: float = 1.0
    measurement_scale: float = 1.0

    def __post_init__(self) -> None:
        if not math.isfinite(self.integrator_shift) or self.integrator_shift > 0:
            raise ConfigError(
                None,
                "integrator_shift",
                f"must be finite and <= 0 rad/s, got {self.integrator_shift}",
                "use a small negative value such as -1e-3",
            )
        if self.state_scaling not in STATE_SCALINGS:
            raise ConfigError(
                None,
                "state_scaling",
                f"unknown value {self.state_scaling!r}",
                f"use one of {', '.join(STATE_SCALINGS)}",
            )
        for name in ("control_scale", "measurement_scale"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(
                    None, name, f"must be finite and > 0, got {v}", "give a positive scale"
                )


@dataclass(frozen=True, eq=False)
class GeneralizedPlant:
    r"""A generalized plant P with inputs [w; u] and outputs [z; y], in design coordinates.

    .. math::

        \dot x = A x + B_1 w + B_2 u, \quad z = C_1 x + D_{11} w + D_{12} u, \quad
        y = C_2 x + D_{21} w

    with D22 = 0. For the LCT plant, w = r (deg), u = u_c (V), z = [z1, z2, z3], y = e (deg).
    The matrices here are scaled (state similarity, s_u, s_e); :meth:`unscale_controller` maps a
    design controller back to e [deg] -> u [V].

    Attributes
    ----------
    A, B, C, D : ndarray
        Design matrices, shapes (n,n), (n,nw+nu), (nz+ny,n), (nz+ny,nw+nu).
    nw, nz, nu, ny : int
        Partition sizes.
    u_scale, y_scale : float
        s_u (V per design unit of u) and s_e (deg per design unit of y).
    state_scales : ndarray
        Diagonal state similarity T (x_unscaled = T x_design), shape (n,).
    A_unscaled, B_unscaled, C_unscaled, D_unscaled : ndarray
        The same plant before any scaling (physical u in V and y in deg).
    plant_true : tuple of ndarray or None
        The unshifted plant (A, B, C) from u_c [V] to theta_A [deg], for margins.
    plant_design : tuple of ndarray or None
        The shifted plant (A, B, C) used in P.
    weights : HinfWeights or None
    conditioning : dict
        Condition figures of the construction (see :func:`build_generalized_plant`).
    options : PlantOptions or None
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    nw: int
    nz: int
    nu: int
    ny: int
    u_scale: float = 1.0
    y_scale: float = 1.0
    state_scales: np.ndarray = field(default_factory=lambda: np.zeros(0))
    A_unscaled: np.ndarray | None = None
    B_unscaled: np.ndarray | None = None
    C_unscaled: np.ndarray | None = None
    D_unscaled: np.ndarray | None = None
    plant_true: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    plant_design: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    weights: HinfWeights | None = None
    conditioning: dict[str, float] = field(default_factory=dict)
    options: PlantOptions | None = None

    @property
    def n(self) -> int:
        return self.A.shape[0]

    def blocks(self) -> dict[str, np.ndarray]:
        """The partitioned design matrices A, B1, B2, C1, C2, D11, D12, D21, D22."""
        nw, nz = self.nw, self.nz
        return {
            "A": self.A,
            "B1": self.B[:, :nw],
            "B2": self.B[:, nw:],
            "C1": self.C[:nz],
            "C2": self.C[nz:],
            "D11": self.D[:nz, :nw],
            "D12": self.D[:nz, nw:],
            "D21": self.D[nz:, :nw],
            "D22": self.D[nz:, nw:],
        }

    def unscale_controller(
        self, Ak: np.ndarray, Bk: np.ndarray, Ck: np.ndarray, Dk: np.ndarray
    ) -> ControllerMatrices:
        """Controller from physical y to physical u: u = s_u K_s(e / s_e)."""
        return Ak, Bk / self.y_scale, Ck * self.u_scale, Dk * (self.u_scale / self.y_scale)

    def unscaled(self) -> GeneralizedPlant:
        """The same plant in physical coordinates (no scaling)."""
        A, B, C, D = self.A_unscaled, self.B_unscaled, self.C_unscaled, self.D_unscaled
        if A is None or B is None or C is None or D is None:  # set together, or not at all
            return self
        n = A.shape[0]
        return GeneralizedPlant(
            A,
            B,
            C,
            D,
            self.nw,
            self.nz,
            self.nu,
            self.ny,
            1.0,
            1.0,
            np.ones(n),
            None,
            None,
            None,
            None,
            self.plant_true,
            self.plant_design,
            self.weights,
            dict(self.conditioning),
            self.options,
        )


def shift_integrator(A: np.ndarray, sigma: float, tol: float = 1e-9) -> tuple[np.ndarray, int]:
    """Move the eigenvalues at s = 0 of A to ``sigma`` by rank-one modal updates.

    Parameters
    ----------
    A : ndarray, (n, n)
    sigma : float
        New eigenvalue, rad/s.
    tol : float
        Eigenvalues with |s| < tol * max(1, ||A||) count as integrators.

    Returns
    -------
    A_shifted : ndarray
    count : int
        Number of integrators moved.
    """
    ev, V = np.linalg.eig(A)
    W = np.linalg.inv(V)
    thr = tol * max(1.0, float(np.linalg.norm(A, 1)))
    out = A.astype(float).copy()
    count = 0
    for i in np.nonzero(np.abs(ev) < thr)[0]:
        v, w = np.real(V[:, i]), np.real(W[i, :])
        out = out + (sigma - ev[i].real) * np.outer(v, w) / float(w @ v)
        count += 1
    return out, count


def system_scaling(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, kind: str
) -> np.ndarray:
    """Diagonal state scales t (x = diag(t) x_s) for ``kind`` in :data:`STATE_SCALINGS`."""
    n = A.shape[0]
    if kind == "none" or n == 0:
        return np.ones(n)
    if kind == "state":
        _, (sc, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
        return np.asarray(sc, float)
    m, p = B.shape[1], C.shape[0]
    k = n + max(m, p)
    M = np.zeros((k, k))
    M[:n, :n] = A
    M[:n, n : n + m] = B
    M[n : n + p, :n] = C
    M[n : n + p, n : n + m] = D
    _, (sc, _) = scipy.linalg.matrix_balance(M, permute=False, separate=True)
    return np.asarray(sc[:n], float)


def scale_plant(gp: GeneralizedPlant, options: PlantOptions) -> GeneralizedPlant:
    """Apply state, control and measurement scaling to an unscaled generalized plant."""
    A, B, C, D = gp.A, gp.B.copy(), gp.C.copy(), gp.D.copy()
    nw, nz = gp.nw, gp.nz
    B[:, nw:] *= options.control_scale
    D[:, nw:] *= options.control_scale
    C[nz:] /= options.measurement_scale
    D[nz:] /= options.measurement_scale
    t = system_scaling(A, B, C, D, options.state_scaling)
    As = A * t[None, :] / t[:, None]
    Bs = B / t[:, None]
    Cs = C * t[None, :]
    cond = dict(gp.conditioning)
    cond["state_scaling_ratio"] = float(t.max() / t.min()) if t.size else 1.0
    cond["A_cond_unscaled"] = float(np.linalg.cond(gp.A)) if gp.n else 1.0
    cond["A_cond_scaled"] = float(np.linalg.cond(As)) if gp.n else 1.0
    cond["system_norm_ratio_unscaled"] = _spread(gp.A, gp.B, gp.C)
    cond["system_norm_ratio_scaled"] = _spread(As, Bs, Cs)
    return GeneralizedPlant(
        As,
        Bs,
        Cs,
        D,
        nw,
        nz,
        gp.nu,
        gp.ny,
        options.control_scale,
        options.measurement_scale,
        t,
        gp.A,
        gp.B,
        gp.C,
        gp.D,
        gp.plant_true,
        gp.plant_design,
        gp.weights,
        cond,
        options,
    )


def _spread(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> float:
    """Ratio of the largest to the smallest nonzero |entry| of [A B; C 0]."""
    vals = np.abs(np.concatenate([A.ravel(), B.ravel(), C.ravel()]))
    vals = vals[vals > 0]
    return float(vals.max() / vals.min()) if vals.size else 1.0


def mixed_sensitivity(
    Ap: np.ndarray,
    Bp: np.ndarray,
    Cp: np.ndarray,
    weights: HinfWeights,
) -> GeneralizedPlant:
    """Assemble z1 = W1 e, z2 = W2 u, z3 = W3 y, e = r - y around a SISO plant (unscaled).

    Parameters
    ----------
    Ap, Bp, Cp : ndarray
        Plant from u (shape (n, 1)) to y (shape (1, n)), strictly proper.
    weights : HinfWeights

    Returns
    -------
    GeneralizedPlant
        States [x_p, x_W1, x_W2, x_W3]; inputs [r, u]; outputs [z1, z2, z3, e].

    Raises
    ------
    SynthesisError
        If a weight is improper or has a pole at 0.
    """
    A1, B1, C1, D1 = weights.W1.to_ss("W1")
    A2, B2, C2, D2 = weights.W2.to_ss("W2")
    A3, B3, C3, D3 = weights.W3.to_ss("W3")
    np_, n1, n2, n3 = Ap.shape[0], A1.shape[0], A2.shape[0], A3.shape[0]
    n = np_ + n1 + n2 + n3
    i1, i2, i3 = np_, np_ + n1, np_ + n1 + n2
    A = np.zeros((n, n))
    B = np.zeros((n, 2))
    C = np.zeros((4, n))
    D = np.zeros((4, 2))
    A[:np_, :np_] = Ap
    B[:np_, 1:] = Bp
    # W1 driven by e = r - Cp x
    A[i1:i2, i1:i2] = A1
    A[i1:i2, :np_] = -B1 @ Cp
    B[i1:i2, 0:1] = B1
    C[0:1, i1:i2] = C1
    C[0:1, :np_] = -D1 @ Cp
    D[0:1, 0:1] = D1
    # W2 driven by u
    A[i2:i3, i2:i3] = A2
    B[i2:i3, 1:2] = B2
    C[1:2, i2:i3] = C2
    D[1:2, 1:2] = D2
    # W3 driven by y = Cp x
    A[i3:, i3:] = A3
    A[i3:, :np_] = B3 @ Cp
    C[2:3, i3:] = C3
    C[2:3, :np_] = D3 @ Cp
    # measurement e = r - y
    C[3:4, :np_] = -Cp
    D[3, 0] = 1.0
    return GeneralizedPlant(
        A, B, C, D, nw=1, nz=3, nu=1, ny=1, weights=weights, state_scales=np.ones(n)
    )


def build_generalized_plant(
    weights: HinfWeights | None = None,
    options: PlantOptions | None = None,
    plant: PlantModel | None = None,
) -> GeneralizedPlant:
    """The LCT mixed-sensitivity generalized plant in design coordinates.

    The plant is :func:`lct_opt.model.plant.build_plant` of the default model, input u_c [V], output
    theta_A in **deg** (seed Eq. 16; the existing P gain is in V/deg), so the controller maps
    an error in deg to volts. The wind torque T_d is not an input of the design.

    Parameters
    ----------
    weights : HinfWeights, optional
        Default: :func:`lct_opt.synth.weights.load_weights` of the shipped file.
    options : PlantOptions, optional
    plant : PlantModel, optional
        Default: the shipped model.

    Returns
    -------
    GeneralizedPlant
        With ``conditioning`` holding ``state_scaling_ratio`` (max/min diagonal scale),
        ``A_cond_unscaled``/``A_cond_scaled`` (2-norm condition numbers) and the entry spreads
        ``system_norm_ratio_*`` of [A B; C 0].
    """
    from lct_opt.synth.weights import load_weights

    w = load_weights() if weights is None else weights
    opts = PlantOptions() if options is None else options
    pm = build_plant(load_model().plant) if plant is None else plant
    Cdeg = pm.C * RAD2DEG
    if opts.integrator_shift < 0:
        Ash, moved = shift_integrator(pm.A, opts.integrator_shift)
    else:
        Ash, moved = pm.A.copy(), 0
    gp = mixed_sensitivity(Ash, pm.B, Cdeg, w)
    gp = GeneralizedPlant(
        gp.A,
        gp.B,
        gp.C,
        gp.D,
        gp.nw,
        gp.nz,
        gp.nu,
        gp.ny,
        weights=w,
        state_scales=np.ones(gp.n),
        plant_true=(pm.A, pm.B, Cdeg),
        plant_design=(Ash, pm.B, Cdeg),
        conditioning={"integrators_shifted": float(moved)},
    )
    return scale_plant(gp, opts)


def check_assumptions(
    gp: GeneralizedPlant, rtol: float = 1e-12, axis_tol: float = 1e-8, axis: bool = True
) -> None:
    """Check the standard H-inf assumptions (A2)-(A4) before a solver is called.

    Parameters
    ----------
    gp : GeneralizedPlant
    rtol : float
        Relative singular-value threshold of a rank loss.
    axis_tol : float
        Eigenvalues of A with |Re s| below this count as on the imaginary axis, rad/s.
    axis : bool
        Also check the j-omega-axis conditions (A3), (A4). The Riccati route needs them; the
        LMI route does not (it keeps the plant's free integrator), only the rank
        conditions (A2).

    Raises
    ------
    SynthesisError
        Naming the first failed condition and what to change.
    """
    b = gp.blocks()
    A, B1, B2, C1, C2 = b["A"], b["B1"], b["B2"], b["C1"], b["C2"]
    D12, D21 = b["D12"], b["D21"]
    if np.any(b["D22"] != 0):
        raise SynthesisError("D22 must be zero (the measurement must not see u directly)")
    s12 = np.linalg.svd(D12, compute_uv=False)
    if D12.shape[1] and (s12.size < D12.shape[1] or s12.min() <= 0.0):
        raise SynthesisError(
            "rank condition (A2) failed: D12 must have full column rank (the control must be "
            "weighted at high frequency). For mixed sensitivity this means W2 != 0; give W2 a "
            "nonzero constant gain (the paper uses 1e-6)"
        )
    s21 = np.linalg.svd(D21, compute_uv=False)
    if D21.shape[0] and (s21.size < D21.shape[0] or s21.min() <= 0.0):
        raise SynthesisError(
            "rank condition (A2) failed: D21 must have full row rank (every measurement must "
            "carry exogenous noise)"
        )
    if not axis:
        return
    n = A.shape[0]
    # (A3)/(A4) can only fail where A has an eigenvalue on the axis (D12, D21 full rank):
    # test there. |Re s| < axis_tol (rad/s) counts as on the axis.
    ev = np.linalg.eigvals(A)
    freqs = sorted({abs(float(x.imag)) for x in ev if abs(x.real) <= axis_tol})
    for wk in freqs:
        M3 = np.block([[A - 1j * wk * np.eye(n), B2], [C1, D12]])
        s3 = np.linalg.svd(M3, compute_uv=False)
        if s3[-1] <= rtol * s3[0]:
            raise SynthesisError(
                f"j-omega-axis rank condition (A3) failed at w = {wk:g} rad/s: "
                f"[A - jwI, B2; C1, D12] loses column rank (a pole or zero of the plant/weights "
                f"on the imaginary axis). Shift it, e.g. integrator_shift = -1e-3"
            )
        M4 = np.block([[A - 1j * wk * np.eye(n), B1], [C2, D21]])
        s4 = np.linalg.svd(M4, compute_uv=False)
        if s4[-1] <= rtol * s4[0]:
            raise SynthesisError(
                f"j-omega-axis rank condition (A4) failed at w = {wk:g} rad/s: "
                f"[A - jwI, B1; C2, D21] loses row rank (the plant's free integrator is not "
                f"seen by the exogenous input). Shift it, e.g. integrator_shift = -1e-3"
            )
