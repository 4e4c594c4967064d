"""``lct-opt wind``: one wind realisation of a scenario as a CSV record, and its figure.

Owns the parser and the thin handler: the realisation is lct_opt.model.wind.realize, the file
format lct_opt.model.wind.record, the numbers lct_opt.analysis.wind_stats and the figure
lct_opt.report.wind. The record it writes (``t_s``, ``v_mps``, ``torque``) is what
``lct-opt simulate --wind-file`` replays: its torque column to the last bit.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lct_opt.cli.common import (
    EXIT_OK,
    add_model_options,
    default_out,
    emit,
    load_model_arg,
    nonneg_int,
)


def positive_seconds(text: str) -> float:
    """An argparse type: a finite number of seconds > 0."""
    import math

    try:
        val = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (math.isfinite(val) and val > 0):
        raise argparse.ArgumentTypeError(f"expected a duration > 0 s, got {text}")
    return val


def _comments(sc, seed: int, model) -> list[str]:
    from lct_opt.io.resources import display_path

    w = model.wind
    adm = (
        w.admittance if w.admittance == "none" else f"{w.admittance}, A = {w.admittance_area:g} m^2"
    )
    return [
        f"lct-opt wind: scenario {sc.name} (vbar {sc.mean_speed:g} m/s, Eq. 35 amplitude "
        f"{sc.gust_amplitude:g} m/s, {sc.gust_scaling} scaling), run seed {seed}, "
        f"{sc.n_steps} samples at dt = {sc.dt:g} s",
        f"model {model.hash[:12]} ({display_path(model.path)}), k_T = {w.k_T!r} N m s^2/m^2, "
        f"admittance {adm}",
        "t_s: time (s); v_mps: free-stream wind at the dish, before the admittance (m/s); "
        "torque: k_T v_e|v_e| of the effective speed, what the simulator applies (N m)",
        "lct-opt simulate --wind-file replays the torque column as written",
    ]


def cmd_wind(args: argparse.Namespace) -> int:
    from lct_opt.analysis.wind_stats import realization_spectra, summarize_realization
    from lct_opt.io.errors import ConfigError
    from lct_opt.model.scenario import load_scenario
    from lct_opt.model.wind import realize, write_wind_record

    model = load_model_arg(args)
    sc = load_scenario(args.scenario)
    if args.duration is not None:
        try:
            sc = sc.with_horizon(args.duration)
        except ValueError as exc:
            raise ConfigError(None, "--duration", str(exc), "give a longer duration") from exc
    real = realize(sc, model.wind, args.seed)
    out = Path(args.out) if args.out else default_out("wind", f"{sc.name}-seed{args.seed}.csv")
    write_wind_record(out, real.t, real.v, real.T_d, _comments(sc, args.seed, model))
    summ = summarize_realization(real, sc, model.wind)
    doc = {"scenario": sc.name, "seed": args.seed, "out": str(out), **summ.as_dict()}
    lines = [
        f"{sc.name} seed {args.seed}: {summ.n_samples} samples over {summ.duration_s:g} s; "
        f"v mean {summ.v_mean_mps:.3f} m/s, std {summ.v_std_mps:.3f} m/s (Eq. 35 amplitude "
        f"{summ.amplitude_mps:.3f} m/s); v_e std {summ.v_e_std_mps:.3f} m/s "
        f"({summ.admittance} admittance); torque mean {summ.torque_mean_Nm:.1f} N m, std "
        f"{summ.torque_std_Nm:.1f} N m",
        f"wrote {out}",
    ]
    if args.plot:
        from lct_opt.report.wind import plot_wind

        spectra = realization_spectra(real, sc, model.wind) if args.psd else None
        title = f"wind {sc.name}, seed {args.seed} ({summ.admittance} admittance)"
        plot_wind(real, args.plot, title=title, spectra=spectra)
        doc["plot"] = str(args.plot)
        lines.append(f"plot: {args.plot}")
    emit(doc, args.json, "\n".join(lines))
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "wind", help="write one wind realisation (t_s, v_mps, torque) as a CSV record"
    )
    add_model_options(p)
    p.add_argument(
        "--scenario", default="v15-a6", metavar="S", help="scenario name or file (default v15-a6)"
    )
    p.add_argument("--seed", type=nonneg_int, default=0, metavar="N", help="run seed (default 0)")
    p.add_argument(
        "--duration",
        type=positive_seconds,
        default=None,
        metavar="SECONDS",
        help="length of the record, s (default: the scenario's horizon); Eq. 35 then scales "
        "the gust over this duration",
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="F.csv",
        help="the record (default out/wind/<scenario>-seed<N>.csv)",
    )
    p.add_argument(
        "--plot",
        default=None,
        metavar="F.png",
        help="draw v, v_e and the torque against time here",
    )
    p.add_argument(
        "--psd",
        action="store_true",
        help="with --plot: add their Welch spectra beside the model's PSDs",
    )
    p.set_defaults(func=cmd_wind)
