"""The analysis subcommands (``analyze rms|freq|bands|report``, ``robust``).

Owns their argument parsers and thin handlers returning exit codes; the analysis results
set is :func:`lct_opt.studies.analysis.run_analysis_set`, written by
:mod:`lct_opt.report.analysis`. No numerics here: every
number comes from lct_opt.analysis.stationary,
lct_opt.analysis.frequency, lct_opt.analysis.bands and lct_opt.analysis.robust. Wire it in with
``register(subparsers)`` from ``lct_opt.cli.main.build_parser``.
"""

from __future__ import annotations

import argparse

from lct_opt.cli.common import (
    add_cluster_options,
    add_model_options,
    default_out,
    emit,
    executor_options,
    load_model_arg,
    nonneg_int,
    positive_float,
    positive_int,
    seed_list,
)
from lct_opt.controllers.catalog import CONTROLLER_NAMES
from lct_opt.parallel.executors import EXECUTORS


def _scenarios(ref: str | None) -> list:
    from lct_opt.model.scenario import list_scenarios, load_scenario

    name = ref or "v15-a6"
    return [load_scenario(n) for n in (list_scenarios() if name == "all" else [name])]


def _executor(args: argparse.Namespace):
    return executor_options(args, args.executor, args.workers)


# ------------------------------------------------------------------------------ handlers


def cmd_analyze_rms(args: argparse.Namespace) -> int:
    """``lct-opt analyze rms``: exact stationary RMS split into bias and fluctuation."""
    from lct_opt.analysis.stationary import stationary_rms
    from lct_opt.tuning.sources import load_gain_sources

    model = load_model_arg(args)
    sources = load_gain_sources(model, args.gains, args.controller, args.hinf, args.force)
    out, lines, code = [], [], 0
    for sc in _scenarios(args.scenario):
        for src in sources:
            r = stationary_rms(src.setup, model, sc, torque=args.torque)
            out.append({"scenario": sc.name, "label": src.label, **r.as_dict()})
            if not r.stable:
                code = 3
                lines.append(
                    f"{sc.name:8s} {src.label:24s} UNSTABLE linear loop "
                    f"(spectral radius {r.spectral_radius:.6g})"
                )
                continue
            lines.append(
                f'{sc.name:8s} {src.label:24s} RMS {r.rms_arcsec:8.4f}"  = sqrt(bias '
                f'{r.bias_arcsec:+8.4f}"^2 + std {r.std_arcsec:7.4f}"^2)  '
                f"[{r.torque} torque, gust std {r.gust_std_m_s:.3f} m/s, "
                f"tau {r.slowest_time_constant_s:.3g} s]"
            )
    emit(out[0] if len(out) == 1 else out, args.json, "\n".join(lines))
    return code


def cmd_analyze_freq(args: argparse.Namespace) -> int:
    """``lct-opt analyze freq``: margins, S/T, T_d -> e and DOB bandwidth (plots with --out)."""
    from lct_opt.analysis.frequency import analyze_controller
    from lct_opt.report.frequency import write_frequency_report
    from lct_opt.tuning.sources import load_gain_sources

    model = load_model_arg(args)
    sources = load_gain_sources(model, args.gains, args.controller, args.hinf, args.force)
    analyses = [analyze_controller(s.setup, model, args.dt, label=s.label) for s in sources]
    summaries = [a.summary() for a in analyses]
    lines = []
    for s in summaries:
        lines.append(
            f"{s['label']:24s} GM {s['first_gain_margin_db']:+6.2f} dB at "
            f"{s['first_phase_crossover_hz']:7.3f} Hz  PM {s['first_phase_margin_deg']:6.1f} deg "
            f"at {s['first_gain_crossover_hz']:6.3f} Hz (first crossovers; "
            f"{len(s['all_gain_crossovers_hz'])} unit-gain crossing(s))  MM "
            f"{s['modulus_margin']:.3f}  disk {s['disk_margin']:.3f} (+-"
            f"{s['disk_gain_margin_db']:.2f} dB, +-{s['disk_phase_margin_deg']:.1f} deg)  "
            f"delay {1e3 * s['delay_margin_s']:.4g} ms" + ("" if s["stable"] else "  UNSTABLE")
        )
        if "dob_T_do_loop_rad_s" in s:
            lines.append(
                f"{'':24s} DOB -3 dB: T_do {s['dob_T_do_loop_rad_s']:.4g} rad/s (loop), "
                f"{s['dob_T_do_analytic_rad_s']:.4g} rad/s (analytic); "
                f"d_hat {s['dob_d_hat_loop_rad_s']:.4g} rad/s (L2/J_A = "
                f"{s['dob_d_hat_analytic_rad_s']:.4g})"
            )
    files = []
    if args.out:
        files = [str(p) for p in write_frequency_report(analyses, args.out)]
        lines += ["wrote:"] + [f"  {f}" for f in files]
    emit({"controllers": summaries, "files": files}, args.json, "\n".join(lines))
    return 0 if all(s["stable"] for s in summaries) else 3


def cmd_analyze_bands(args: argparse.Namespace) -> int:
    """``lct-opt analyze bands``: the error variance by frequency band, without and with the
    admittance."""
    from lct_opt.report.bands import bands_markdown, write_bands_report
    from lct_opt.studies.bands import band_study

    model = load_model_arg(args)
    sc = _scenarios(args.scenario)
    if len(sc) != 1:
        from lct_opt.io.errors import LctOptError

        raise LctOptError("analyze bands: give one scenario (--scenario v15-a6), not 'all'")
    out = args.out or default_out("analysis", "bands")
    rows = band_study(model, sc[0], args.gains or (), args.hinf, args.force)
    files = write_bands_report(rows, out, sc[0].dt)
    text = bands_markdown(rows) + "wrote:\n" + "\n".join(f"  {f}" for f in files)
    emit({"rows": [r.as_dict() for r in rows], "files": [str(f) for f in files]}, args.json, text)
    return 0 if all(r.stable for r in rows) else 3


def _robust_text(results) -> list[str]:
    lines = []
    for r in results:
        metrics = ["stationary"] + (["simulated"] if r.simulated else [])
        for m in metrics:
            s = r.stats(m)
            lines.append(
                f"{r.label:24s} {m:10s} stable {s.stable_fraction:6.1%}  median "
                f'{s.median:7.4g}"  p90 {s.p90:7.4g}"  worst {s.worst:7.4g}"  pass '
                f'{s.pass_rate:6.1%}  (nominal {s.nominal:.4g}")'
            )
        lines.append(
            f"{'':24s} linear loop stable on {r.linear_stable_fraction:.1%} of plants "
            f"({r.linear_stable_fraction_7:.1%} without the extra mode); {len(r.samples)} "
            f"plants in {r.wall_s:.1f} s"
        )
    return lines


def cmd_robust(args: argparse.Namespace) -> int:
    """``lct-opt robust``: plant Monte Carlo of one or more gain sets."""
    from lct_opt.analysis.robust import run_robust
    from lct_opt.analysis.robust_spec import load_robust_spec
    from lct_opt.io.progress import Stages
    from lct_opt.report.robust import write_robust_report
    from lct_opt.tuning.sources import load_gain_sources

    model = load_model_arg(args)
    spec = load_robust_spec(args.spec)
    gains_files = args.gains or [None]
    sources = []
    for g in gains_files:
        ctrls = args.controller or (None if g and str(g).endswith(".json") else spec.controllers)
        sources += load_gain_sources(model, g, ctrls, args.hinf, args.force)
    results = []
    opts = _executor(args)
    for src in sources:
        with Stages("robust", {}, "batch") as bars:

            def tick(done: int, total: int, label: str = src.label) -> None:
                bars.report(label, done, total=total)

            results.append(
                run_robust(
                    src.setup,
                    model,
                    spec,
                    label=src.label,
                    n_samples=args.samples,
                    executor=opts,
                    progress=tick,
                )
            )
    lines = _robust_text(results)
    files = []
    if args.out:
        files = [str(p) for p in write_robust_report(results, args.out)]
        lines += ["wrote:"] + [f"  {f}" for f in files]
    doc = {"results": [r.to_dict() for r in results], "files": files}
    emit(doc, args.json, "\n".join(lines))
    return 0


def cmd_analyze_report(args: argparse.Namespace) -> int:
    """``lct-opt analyze report``: write the analysis results under a directory."""
    from lct_opt.io import progress
    from lct_opt.io.progress import Stages
    from lct_opt.report.analysis import write_analysis_set
    from lct_opt.studies.analysis import run_analysis_set

    model = load_model_arg(args)
    with Stages("analyze report", {}, "task") as bars:
        aset = run_analysis_set(
            model,
            seeds=args.seeds,
            gains=args.gains or (),
            spec=args.spec,
            n_samples=args.samples,
            executor=_executor(args),
            hinf=args.hinf,
            force=args.force,
            progress=lambda stage, done, total: bars.report(stage, done, total=total),
        )
    progress.note(f"writing the tables and figures under {args.out}")
    files = write_analysis_set(aset, args.out)
    emit(
        {"files": [str(f) for f in files]},
        args.json,
        "wrote:\n" + "\n".join(f"  {f}" for f in files),
    )
    return 0


# ------------------------------------------------------------------------------ parsers


def _common(p: argparse.ArgumentParser) -> None:
    add_model_options(p)
    p.add_argument(
        "--hinf",
        default=None,
        metavar="F",
        help="H-inf controller file (default: the one designed for the model)",
    )
    p.add_argument("--force", action="store_true", help="load a gain set tuned on another model")


def _executor_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--executor", default="serial", choices=EXECUTORS, help="where batches run (default serial)"
    )
    p.add_argument(
        "--workers", type=nonneg_int, default=0, help="worker processes (0: one per core)"
    )
    add_cluster_options(p)


def register(subparsers) -> None:
    """Add ``analyze {rms,freq,bands,report}`` and ``robust`` to an argparse subparsers object.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        From ``parser.add_subparsers(...)`` in ``lct_opt.cli.main.build_parser``; every parser
        sets ``func`` to its handler, as the other subcommands do.
    """
    an = subparsers.add_parser("analyze", help="exact stationary RMS, frequency views, reports")
    asub = an.add_subparsers(dest="analysis", required=True)

    p = asub.add_parser("rms", help="exact stationary RMS, split into bias and fluctuation")
    _common(p)
    p.add_argument(
        "--gains", default=None, help="gain set: TOML (default tuning/default_gains.toml) or JSON"
    )
    p.add_argument(
        "--controller",
        action="append",
        choices=CONTROLLER_NAMES,
        default=None,
        help="controller (repeatable; default: all four, or the JSON gain set's)",
    )
    p.add_argument("--scenario", default=None, help="scenario name, file, or 'all' (v15-a6)")
    p.add_argument(
        "--torque",
        default="linear",
        choices=("linear", "quadratic"),
        help="torque model: linearised about the mean, or with the dv^2 term",
    )
    p.set_defaults(func=cmd_analyze_rms)

    p = asub.add_parser("freq", help="S, T, T_d -> e, margins and DOB bandwidth")
    _common(p)
    p.add_argument("--gains", default=None, help="gain set: TOML or JSON")
    p.add_argument(
        "--controller",
        action="append",
        choices=CONTROLLER_NAMES,
        default=None,
        help="controller (repeatable; default: all four, or the JSON gain set's)",
    )
    p.add_argument("--dt", type=positive_float, default=1e-3, help="loop step, s")
    p.add_argument(
        "--out",
        default=None,
        help="write the Bode, Nyquist and disturbance figures and the margins tables here",
    )
    p.set_defaults(func=cmd_analyze_freq)

    p = asub.add_parser(
        "bands", help="error variance by frequency band, without and with the admittance"
    )
    _common(p)
    p.add_argument("--scenario", default=None, help="scenario name or file (default v15-a6)")
    p.add_argument(
        "--gains",
        nargs="+",
        action="extend",
        default=None,
        metavar="F",
        help="gain sets for the LQR-DOB rows: a tuned JSON set replaces its controller's row, "
        "a TOML set both LQR-DOB rows (default: the shipped default gains; P and H-inf always "
        "run with them)",
    )
    p.add_argument(
        "--out", default=None, help="write bands.md/.csv/.json here (default out/analysis/bands)"
    )
    p.set_defaults(func=cmd_analyze_bands)

    p = asub.add_parser("report", help="write the analysis results under a directory")
    _common(p)
    _executor_args(p)
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument(
        "--seeds",
        type=seed_list,
        default=seed_list("100-163"),
        metavar="SEEDS",
        help="wind seeds per exact-against-simulated cell (default 100-163)",
    )
    p.add_argument(
        "--gains",
        action="append",
        default=None,
        help="gain set to compare against the defaults (repeatable)",
    )
    p.add_argument("--spec", default=None, help="robustness spec (default tuning/robust.toml)")
    p.add_argument(
        "--samples", type=positive_int, default=None, help="plants (default: the spec's)"
    )
    p.set_defaults(func=cmd_analyze_report)
    _register_robust(subparsers)


def _register_robust(subparsers) -> None:
    """Add ``robust`` (the plant Monte Carlo) to the top-level subparsers."""
    p = subparsers.add_parser("robust", help="plant Monte Carlo: stability, RMS distribution")
    _common(p)
    _executor_args(p)
    p.add_argument(
        "--gains",
        action="append",
        default=None,
        help="gain set, TOML or JSON (repeatable; default tuning/default_gains.toml)",
    )
    p.add_argument(
        "--controller",
        action="append",
        choices=CONTROLLER_NAMES,
        default=None,
        help="controllers for TOML gain sets (default: the spec's)",
    )
    p.add_argument("--spec", default=None, help="robustness spec (default tuning/robust.toml)")
    p.add_argument(
        "--samples", type=positive_int, default=None, help="plants (default: the spec's)"
    )
    p.add_argument("--out", default=None, help="write the Markdown/CSV/PNG report here")
    p.set_defaults(func=cmd_robust)
