"""The text of ``lct-opt model``; formatting only."""

from __future__ import annotations


def format_model_report(rep: dict) -> str:
    """Human-readable text of :func:`model_report`."""
    lines = [f"model: {rep['model_file']}  (hash {rep['model_hash'][:12]})"]
    if rep["calibration"]:
        lines.append(f"calibration overlay: {rep['calibration']}")
    lines.append("open-loop modes:")
    for r in rep["modes"]:
        lines.append(
            f"  {r['freq_hz']:9.4f} Hz  zeta {r['damping']:7.4f}  "
            f"pole {r['pole_re']:+.4g}{r['pole_im']:+.4g}j  {r['kind']}"
        )
    lines += [f"  note: {n}" for n in rep["notes"]]
    lines.append(
        f"slew-rate limit: {rep['slew_limit_deg_s']:.4f} deg/s at U_COM "
        f"(K_amp U_COM/(K_b N) = {rep['slew_limit_simple_deg_s']:.4f} deg/s ignores damping)"
    )
    dc = rep["dc"]
    lines += [
        "DC relations (antenna held still against a constant torque T_d):",
        f"  armature current   I = {dc['current_per_torque_A_per_Nm']:.6g} A per N m",
        f"  command voltage  u_c = {dc['voltage_per_torque_V_per_Nm']:.6g} V per N m",
        f"  P offset (K_p = {dc['K_p_V_per_deg']:g} V/deg): "
        f"{dc['p_offset_arcsec_per_kNm']:.4g} arcsec per kN m; "
        f"P saturates for |e| > {dc['saturation_error_deg']:.3g} deg",
        f"  reducer deflection {dc['reducer_stiffness_deflection_arcsec_per_kNm']:.4g} arcsec "
        "per kN m",
        f"  k_T = {dc['k_T_Nm_s2_per_m2']:.4g} N m s^2/m^2 "
        f"(physical {dc['k_T_physical_Nm_s2_per_m2']:.4g})",
    ]
    w = rep["wind"]
    for v, e in rep["davenport_fit_db_1e-3_to_50Hz"].items():
        lines.append(
            f"  Davenport filter fit at {v:>2} m/s (L_u {w['L_u_m']:.0f} m): max "
            f"{e['max_db']:.3f} dB, RMS {e['rms_db']:.3f} dB over 1e-3 to 50 Hz"
        )
    lines.append(f"  aerodynamic admittance: {w['admittance']} (area {w['area_m2']:.2f} m^2)")
    for v, e in w.get("admittance_fit_db_1e-3_to_50Hz", {}).items():
        lines.append(
            f"  admittance fit at {v:>2} m/s: max {e['max_db']:.3f} dB, RMS {e['rms_db']:.3f} dB "
            "over 1e-3 to 50 Hz"
        )
    if "chi2_at_13Hz_15mps" in w:
        lines.append(f"  admittance chi^2 at 13 Hz, 15 m/s: {w['chi2_at_13Hz_15mps']:.3g}")
    for v, T in dc["mean_wind_torque_Nm"].items():
        lines.append(
            f"  mean wind {v:>2} m/s: T = {T:9.1f} N m, P offset "
            f"{dc['p_offset_at_mean_wind_arcsec'][v]:+.3f} arcsec"
        )
    return "\n".join(lines)
