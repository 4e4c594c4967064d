"""The Riccati route: SLICOT SB10AD/SB10FD in a child process; computes no figure of merit.

Owns the slycot calls, the child process that bounds their run time, and the back-off. Must not
compute figures of merit (that is :mod:`lct_opt.synth.result`, independent of SLICOT).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from lct_opt.io.errors import ConfigError, SynthesisError
from lct_opt.synth._deadline import START_METHODS, run_with_deadline
from lct_opt.synth.plant import GeneralizedPlant, check_assumptions
from lct_opt.synth.result import HinfResult, make_result

SLICOT_INFO = {
    1: "j-omega-axis rank condition (A3) failed: [A - jwI, B2; C1, D12] lost column rank",
    2: "j-omega-axis rank condition (A4) failed: [A - jwI, B1; C2, D21] lost row rank",
    3: "rank condition (A2) failed: D12 has not full column rank (to sqrt(eps))",
    4: "rank condition (A2) failed: D21 has not full row rank (to sqrt(eps))",
    5: "the SVD of [A B2; C1 D12], [A B1; C2 D21], D12 or D21 did not converge",
    6: "the controller is not admissible: gamma is too small",
    7: "the X-Riccati equation was not solved (gamma too small or numerical difficulties)",
    8: "the Y-Riccati equation was not solved (gamma too small or numerical difficulties)",
    9: "the determinant of Im2 + Tu*D11HAT*Ty*D22 is zero",
    10: "numerical problems estimating singular values of D1111, D1112, D1111', D1121'",
    11: "Inp2 - D22*DK or Im2 - DK*D22 is singular to working precision",
    12: "no stabilizing controller was found (gamma too small)",
}
"""SLICOT SB10AD/SB10FD error codes, as documented in slycot 0.7.1."""

GAMMA_TOO_SMALL = (6, 7, 8, 12)


@dataclass(frozen=True)
class RiccatiOptions:
    """Options of the SLICOT route.

    Attributes
    ----------
    gamma_start : float
        Starting gamma of SB10AD's bisection (job = 1), 1. Must be admissible; it is raised
        tenfold (up to ``gamma_max``) while SB10AD reports it too small.
    gamma_max : float
        Largest gamma tried, 1. No admissible controller below it raises SynthesisError.
    gtol : float
        SB10AD's gamma tolerance (0 selects sqrt(eps)), 1.
    actol : float
        SB10AD's bound on closed-loop pole real parts for "stable", rad/s (<= 0).
    job : int
        SB10AD job: 1 bisection, 2 scan, 3 both, 4 suboptimal at gamma_start only.
    backoff : float
        Final gamma = backoff * gamma_opt, re-solved with SB10FD for a better-conditioned
        controller; 1 keeps SB10AD's controller.
    backoff_step : float
        Factor applied to the back-off while the independent check fails, 1.
    max_backoff : float
        Largest back-off tried before giving up, 1.
    verify_rtol : float
        The controller is accepted when its recomputed closed-loop norm is <= gamma (1 + rtol)
        and the closed loop is stable.
    time_limit_s : float
        Deadline of the child process running SLICOT, s.
    start_method : str
        Multiprocessing start method of that child ("fork", "spawn" or "forkserver").
    """

    gamma_start: float = 1e3
    gamma_max: float = 1e8
    gtol: float = 0.0
    actol: float = 0.0
    job: int = 1
    backoff: float = 1.02
    backoff_step: float = 1.02
    max_backoff: float = 2.0
    verify_rtol: float = 1e-3
    time_limit_s: float = 30.0
    start_method: str = "fork"

    def __post_init__(self) -> None:
        if not (self.gamma_start > 0 and self.gamma_max >= self.gamma_start):
            raise ConfigError(
                None,
                "gamma_start",
                "need 0 < gamma_start <= gamma_max",
                "give a large admissible start such as 1e3",
            )
        if self.gtol < 0 or self.actol > 0:
            raise ConfigError(
                None,
                "gtol/actol",
                "need gtol >= 0 and actol <= 0",
                "use gtol = 0 (sqrt(eps)) and actol = 0",
            )
        if self.job not in (1, 2, 3, 4):
            raise ConfigError(None, "job", f"unknown SB10AD job {self.job}", "use 1, 2, 3 or 4")
        if not (1.0 <= self.backoff <= self.max_backoff) or self.backoff_step <= 1.0:
            raise ConfigError(
                None,
                "backoff",
                "need 1 <= backoff <= max_backoff and backoff_step > 1",
                "use backoff = 1.02, backoff_step = 1.02, max_backoff = 2",
            )
        if not (self.time_limit_s > 0 and math.isfinite(self.time_limit_s)):
            raise ConfigError(None, "time_limit_s", "must be finite and > 0", "give seconds")
        if self.start_method not in START_METHODS:
            raise ConfigError(
                None,
                "start_method",
                f"unknown {self.start_method!r}",
                f"use one of {', '.join(START_METHODS)}",
            )


def _sb10ad_search(
    slycot: Any,
    SlycotError: type[Exception],
    payload: dict[str, Any],
    out: dict[str, Any],
    t0: float,
) -> tuple | None:
    """SB10AD from ``gamma_start``, raised tenfold while too small; None after a failure.

    Records each rejected start in ``out["attempts"]``; on failure ``out`` gets the error.
    """
    A, B, C, D = payload["A"], payload["B"], payload["C"], payload["D"]
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    gamma = payload["gamma_start"]
    while True:
        try:
            res = slycot.sb10ad(
                n,
                m,
                p,
                payload["ncon"],
                payload["nmeas"],
                gamma,
                A,
                B,
                C,
                D,
                job=payload["job"],
                gtol=payload["gtol"],
                actol=payload["actol"],
            )
            break
        except SlycotError as exc:
            info = int(getattr(exc, "info", -1))
            out["attempts"].append((gamma, info))
            if info in GAMMA_TOO_SMALL and gamma * 10 <= payload["gamma_max"]:
                gamma *= 10.0
                continue
            out.update(
                error=str(exc).strip(), info=info, gamma=gamma, time_s=time.perf_counter() - t0
            )
            return None
    out["gamma_start_used"] = gamma
    return res


def _sb10fd_levels(
    slycot: Any, SlycotError: type[Exception], payload: dict[str, Any], gamma_est: float
) -> list[dict[str, Any]]:
    """SB10FD at each back-off level x gamma_est: the controller, or the error, per level."""
    A, B, C, D = payload["A"], payload["B"], payload["C"], payload["D"]
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    ncon, nmeas = payload["ncon"], payload["nmeas"]
    levels = []
    for lvl in payload["levels"]:
        g = lvl * gamma_est
        t1 = time.perf_counter()
        try:
            Ak, Bk, Ck, Dk, rc = slycot.sb10fd(n, m, p, ncon, nmeas, g, A, B, C, D)
            levels.append(
                {
                    "gamma": g,
                    "Ak": Ak,
                    "Bk": Bk,
                    "Ck": Ck,
                    "Dk": Dk,
                    "rcond": np.asarray(rc, float),
                    "time_s": time.perf_counter() - t1,
                }
            )
        except SlycotError as exc:
            levels.append(
                {
                    "gamma": g,
                    "info": int(getattr(exc, "info", -1)),
                    "error": str(exc).strip(),
                    "time_s": time.perf_counter() - t1,
                }
            )
    return levels


def _sb10_worker(conn: Any, payload: dict[str, Any]) -> None:
    """Child process: SB10AD search, then SB10FD at each back-off level; sends one dict."""
    try:
        import slycot
        from slycot.exceptions import SlycotError
    except ImportError as exc:  # pragma: no cover - slycot is a dependency
        conn.send({"error": f"slycot is not available ({exc}); pip install slycot", "info": -1})
        conn.close()
        return
    out: dict[str, Any] = {"attempts": []}
    t0 = time.perf_counter()
    res = _sb10ad_search(slycot, SlycotError, payload, out, t0)
    if res is not None:
        out["search_time_s"] = time.perf_counter() - t0
        gamma_est = float(res[0])
        out["gamma_est"] = gamma_est
        out["sb10ad"] = {
            "Ak": res[1],
            "Bk": res[2],
            "Ck": res[3],
            "Dk": res[4],
            "rcond": np.asarray(res[9], float),
        }
        out["levels"] = _sb10fd_levels(slycot, SlycotError, payload, gamma_est)
        out["time_s"] = time.perf_counter() - t0
    conn.send(out)
    conn.close()


def _payload(gp: GeneralizedPlant, opts: RiccatiOptions) -> dict[str, Any]:
    """What the child needs: Fortran-ordered matrices, SB10AD settings, back-off levels."""
    levels = []
    b = opts.backoff
    while b <= opts.max_backoff * (1 + 1e-12):
        levels.append(b)
        b *= opts.backoff_step
    return {
        "A": np.asfortranarray(gp.A),
        "B": np.asfortranarray(gp.B),
        "C": np.asfortranarray(gp.C),
        "D": np.asfortranarray(gp.D),
        "ncon": gp.nu,
        "nmeas": gp.ny,
        "gamma_start": opts.gamma_start,
        "gamma_max": opts.gamma_max,
        "gtol": opts.gtol,
        "actol": opts.actol,
        "job": opts.job,
        "levels": levels if opts.backoff > 1.0 else levels[1:],
    }


def _search_error(out: dict[str, Any], opts: RiccatiOptions) -> SynthesisError:
    """The error of a failed SB10AD search, naming the SLICOT condition."""
    info = out.get("info", -1)
    cond = SLICOT_INFO.get(info, out["error"])
    if info in GAMMA_TOO_SMALL:
        return SynthesisError(
            f"SB10AD: {cond}; no admissible controller up to gamma = {out.get('gamma'):g} "
            f"(gamma_max = {opts.gamma_max:g}): the weights cannot be met by any "
            f"stabilizing controller at that level. Relax the weights or raise gamma_max"
        )
    return SynthesisError(f"SB10AD (info = {info}): {cond}")


def _candidates(
    out: dict[str, Any], opts: RiccatiOptions
) -> list[tuple[float, dict[str, Any], str]]:
    """(gamma, controller, which) in the order they are tried: SB10AD's (no back-off), SB10FD's."""
    gamma_est = float(out["gamma_est"])
    candidates: list[tuple[float, dict[str, Any], str]] = []
    if opts.backoff == 1.0:
        candidates.append((gamma_est, out["sb10ad"], "sb10ad"))
    for lvl in out["levels"]:
        if "error" not in lvl:
            candidates.append((lvl["gamma"], lvl, "sb10fd"))
    if not candidates:
        raise SynthesisError(
            f"SB10FD failed at every back-off level up to "
            f"{opts.max_backoff:g} x gamma_opt = {gamma_est:g}"
        )
    return candidates


def _conditioning(rc: np.ndarray, rc_ad: np.ndarray) -> dict[str, float]:
    """SLICOT's reciprocal condition numbers of a candidate and of SB10AD's Riccati solutions."""
    return {
        "rcond_control_transform": float(rc[0]),
        "rcond_measurement_transform": float(rc[1]),
        "rcond_x_riccati": float(rc[2]),
        "rcond_y_riccati": float(rc[3]),
        "sb10ad_rcond_x_riccati": float(rc_ad[2]),
        "sb10ad_rcond_y_riccati": float(rc_ad[3]),
    }


def _first_accepted(
    gp: GeneralizedPlant,
    out: dict[str, Any],
    candidates: list[tuple[float, dict[str, Any], str]],
    opts: RiccatiOptions,
    wall: float,
) -> HinfResult:
    """Check each candidate independently; return the first accepted one, else raise."""
    gamma_est = float(out["gamma_est"])
    rc_ad = out["sb10ad"]["rcond"]
    notes: list[str] = []
    if out["attempts"]:
        notes.append(
            f"gamma_start raised to {out['gamma_start_used']:g} after SB10AD reported it too small"
        )
    last: HinfResult | None = None
    for g, cand, which in candidates:
        res = make_result(
            gp,
            cand["Ak"],
            cand["Bk"],
            cand["Ck"],
            cand["Dk"],
            gamma=g,
            gamma_opt=gamma_est,
            method="riccati",
            solve_time_s=float(out.get("time_s", wall)),
            conditioning=_conditioning(cand["rcond"], rc_ad),
            options={
                "plant": asdict(gp.options) if gp.options else None,
                "solver": asdict(opts),
                "controller_from": which,
                "backoff_used": g / gamma_est,
            },
            notes=tuple(notes),
        )
        last = res
        if res.stable and res.hinf_norm <= g * (1.0 + opts.verify_rtol):
            return res
        notes.append(
            f"{which} at gamma = {g:.6g} rejected: stable = {res.stable}, "
            f"recomputed norm = {res.hinf_norm:.6g}"
        )
    raise SynthesisError(
        f"no SLICOT controller passed the independent check (closed loop stable and norm <= "
        f"gamma (1 + {opts.verify_rtol:g})) up to back-off {opts.max_backoff:g}; last: "
        f"stable = {last.stable if last else None}, norm = "
        f"{last.hinf_norm if last else math.nan:.6g}. Try another state_scaling or a larger "
        f"max_backoff"
    )


def solve_riccati(gp: GeneralizedPlant, options: RiccatiOptions | None = None) -> HinfResult:
    """H-inf synthesis by SLICOT SB10AD (job 1 bisection) and SB10FD at a backed-off gamma.

    The SLICOT calls run in a child process killed at ``options.time_limit_s``. Each candidate
    controller is checked independently (:func:`lct_opt.synth.result.make_result`); the first
    back-off level whose closed loop is stable with recomputed norm <= gamma (1 + verify_rtol)
    is returned.

    Parameters
    ----------
    gp : GeneralizedPlant
    options : RiccatiOptions, optional

    Returns
    -------
    HinfResult
        ``method = "riccati"``; ``gamma_opt`` is SB10AD's estimate, ``gamma`` the level of the
        returned controller; ``conditioning`` has SLICOT's reciprocal condition numbers
        ``rcond_control_transform``, ``rcond_measurement_transform``, ``rcond_x_riccati``,
        ``rcond_y_riccati``.

    Raises
    ------
    SynthesisError
        Naming the failed condition (rank conditions, no admissible gamma below gamma_max,
        time limit, failed independent check).
    """
    opts = RiccatiOptions() if options is None else options
    check_assumptions(gp)
    payload = _payload(gp, opts)
    t0 = time.perf_counter()
    out = run_with_deadline(
        _sb10_worker, payload, opts.time_limit_s, opts.start_method, what="SLICOT SB10AD/SB10FD"
    )
    wall = time.perf_counter() - t0
    if "error" in out:
        raise _search_error(out, opts)
    return _first_accepted(gp, out, _candidates(out, opts), opts, wall)
