"""What ``lct-opt model`` reports: modes, slew limit and DC relations, against the paper.

Owns the comparison with the paper's stated figures; computes from lct_opt.model.plant only.
"""

from __future__ import annotations

import math
from typing import Any

from lct_opt.io.resources import display_path
from lct_opt.model.paper import F1_HZ as PAPER_F1_HZ
from lct_opt.model.paper import F2_HZ as PAPER_F2_HZ
from lct_opt.model.paper import ZETA2 as PAPER_ZETA2
from lct_opt.model.params import ModelData
from lct_opt.model.plant import RAD2ARCSEC, RAD2DEG, build_plant


def _classify(freq_hz: float, damping: float, pole: complex) -> str:
    if abs(pole) < 1e-6:
        return "free integrator (azimuth angle)"
    if abs(pole.imag) < 1e-9:
        return "real pole"
    if abs(freq_hz - PAPER_F2_HZ) < 0.05 and abs(damping - PAPER_ZETA2) < 2e-3:
        return "reflector structural mode (seed Eq. 6-8)"
    return "drive-train mode (motor inertia on reducer stiffness against the antenna)"


def _wind_summary(model: ModelData) -> dict:
    """The wind constants in force, and the admittance with its fit error in dB."""
    import numpy as np

    from lct_opt.model.wind.admittance import admittance_filter, davenport_admittance

    w = model.wind
    out = {
        "L_u_m": w.L_u,
        "kappa": w.kappa,
        "k_T": w.k_T,
        "k_T_physical": w.k_T_physical,
        "admittance": w.admittance,
        "area_m2": w.admittance_area,
    }
    if w.admittance == "davenport":
        f = np.geomspace(1e-3, 50.0, 2001)
        err = {}
        for v in (10.0, 15.0, 20.0):
            adm = admittance_filter("davenport", v, w.admittance_area)
            assert adm is not None
            e = 10 * np.log10(
                np.abs(adm.transfer(f)) ** 2 / davenport_admittance(f, v, w.admittance_area)
            )
            err[f"{v:g}"] = {
                "max_db": float(np.max(np.abs(e))),
                "rms_db": float(np.sqrt(np.mean(e**2))),
            }
        out["admittance_fit_db_1e-3_to_50Hz"] = err
        out["chi2_at_13Hz_15mps"] = float(
            davenport_admittance(np.array([13.0]), 15.0, w.admittance_area)[0]
        )
    if w.admittance == "rational":
        out["poles_hz"] = list(w.admittance_poles_hz)
        out["zeros_hz"] = list(w.admittance_zeros_hz)
    return out


def model_report(model: ModelData) -> dict:
    """Modes, slew limit and DC relations of a model, with the paper's figures beside them.

    Returns
    -------
    dict
        JSON-ready; keys include ``modes_hz``, ``damping``, ``slew_limit_deg_s``.
    """
    plant = build_plant(model.plant)
    p = model.plant
    modes = plant.modes()
    rows: list[dict[str, Any]] = [
        {
            "freq_hz": float(m.freq_hz),
            "damping": float(m.damping),
            "pole_re": float(m.pole.real),
            "pole_im": float(m.pole.imag),
            "kind": _classify(m.freq_hz, m.damping, m.pole),
        }
        for m in modes
    ]
    rigid_hz = math.sqrt(p.K_RDC / p.J_A) / (2 * math.pi)
    refl = [r for r in rows if r["kind"].startswith("reflector")]
    notes = [
        f"reflector mode: model {refl[0]['freq_hz']:.4f} Hz, zeta {refl[0]['damping']:.4f}; "
        f"paper {PAPER_F2_HZ} Hz, zeta {PAPER_ZETA2} (agrees: the mode is driven by the rigid "
        "body and does not react on it)"
        if refl
        else "no mode at the paper's 13.004 Hz",
        f"paper's f1 = {PAPER_F1_HZ} Hz cannot follow from its own J_A and K_RDC: "
        f"sqrt(K_RDC/J_A)/2pi = {rigid_hz:.2f} Hz; with the motor on the reducer the model's "
        "drive-train mode sits near 13.4 Hz instead",
    ]
    slew = plant.slew_limit_rad_s()
    slew_simple = p.K_amp * p.U_COM / (p.K_b * p.N)
    k_T = model.wind.k_T
    torque_at = {str(v): k_T * v * v for v in (10, 15, 20)}
    off = plant.p_offset_deg_per_torque(model.K_p)
    from lct_opt.model.wind.filter import davenport_filter

    fit = {}
    for v in (10.0, 15.0, 20.0):
        err = davenport_filter(v, model.wind.L_u, model.wind.kappa).fit_error_db(1e-3, 50.0)
        fit[f"{v:g}"] = {"max_db": float(err.max_db), "rms_db": float(err.rms_db)}
    return {
        "davenport_fit_db_1e-3_to_50Hz": fit,
        "wind": _wind_summary(model),
        "model_file": display_path(model.path),
        "model_hash": model.hash,
        "calibration": display_path(model.calibration_path),
        "modes_hz": [r["freq_hz"] for r in rows],
        "damping": [r["damping"] for r in rows],
        "modes": rows,
        "paper": {"f2_hz": PAPER_F2_HZ, "zeta2": PAPER_ZETA2, "f1_hz": PAPER_F1_HZ},
        "notes": notes,
        "slew_limit_deg_s": slew * RAD2DEG,
        "slew_limit_simple_deg_s": slew_simple * RAD2DEG,
        "dc": {
            "current_per_torque_A_per_Nm": plant.steady_current_per_torque(),
            "voltage_per_torque_V_per_Nm": plant.steady_voltage_per_torque(),
            "p_offset_arcsec_per_kNm": off * 1000 * 3600,
            "K_p_V_per_deg": model.K_p,
            "saturation_error_deg": p.U_COM / model.K_p,
            "k_T_Nm_s2_per_m2": k_T,
            "k_T_physical_Nm_s2_per_m2": model.wind.k_T_physical,
            "mean_wind_torque_Nm": torque_at,
            "p_offset_at_mean_wind_arcsec": {v: T * off * 3600 for v, T in torque_at.items()},
            "reducer_stiffness_deflection_arcsec_per_kNm": 1000 / p.K_RDC * RAD2ARCSEC,
        },
    }
