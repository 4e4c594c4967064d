"""``lct-opt synth``: H-inf synthesis by the Riccati route, the LMI route, or H2/H-inf by LMIs."""

from __future__ import annotations

import argparse
from pathlib import Path

from lct_opt.cli.common import (
    EXIT_OK,
    EXIT_UNSTABLE_DESIGN,
    add_model_options,
    default_out,
    emit,
    load_model_arg,
    nonneg_int,
    positive_float,
)


def _options(args: argparse.Namespace):
    import dataclasses

    from lct_opt.synth import SynthesisOptions

    opts = SynthesisOptions()
    if args.time_limit is not None:
        opts = dataclasses.replace(
            opts,
            riccati=dataclasses.replace(opts.riccati, time_limit_s=args.time_limit),
            lmi=dataclasses.replace(opts.lmi, time_limit_s=args.time_limit),
        )
    if args.backoff is not None:
        opts = dataclasses.replace(
            opts, riccati=dataclasses.replace(opts.riccati, backoff=args.backoff)
        )
    return dataclasses.replace(opts, **_lmi_requests(args))


def _lmi_requests(args: argparse.Namespace) -> dict:
    """The LMI routes' requests: pole region, gamma bound, gain bound, design scenario."""
    from lct_opt.io.errors import ConfigError
    from lct_opt.synth import DEFAULT_H2_SCENARIO, GainBound, PoleRegion

    lmi_only = {"--pole-region": args.pole_region, "--gain-bound": args.gain_bound}
    if args.method == "riccati":
        given = [k for k, v in lmi_only.items() if v is not None]
        if given or args.gamma_max is not None:
            raise ConfigError(
                None,
                (given or ["--gamma-max"])[0],
                "only the LMI routes take it",
                "use --method lmi or --method h2hinf",
            )
    return {
        "region": PoleRegion() if args.pole_region is None else PoleRegion.parse(args.pole_region),
        "gamma_max": args.gamma_max,
        "gain_bound": None if args.gain_bound is None else GainBound.parse(args.gain_bound),
        "scenario": args.scenario or DEFAULT_H2_SCENARIO,
    }


def _pairs(poles) -> list[list[float]]:
    return [[float(p.real), float(p.imag)] for p in poles]


def _summary(res, out: Path, red) -> dict:
    d = res.to_dict()
    summary = {
        "gamma": res.gamma,
        "gamma_opt": res.gamma_opt,
        "hinf_norm": res.hinf_norm,
        "stable": res.stable,
        "stable_true_plant": res.stable_true_plant,
        "gain_margin": d["gain_margin"],
        "phase_margin_deg": d["phase_margin_deg"],
        "crossover_rad_s": d["crossover_rad_s"],
        "order": res.order,
        "closed_loop_poles": _pairs(res.loop_poles),
        "pole_region": res.design.get("pole_region"),
        "gamma_max": res.gamma_max,
        "h2_norm": res.h2_norm,
        "h2_norm_continuous": res.h2_norm_continuous,
        "h2_bound": res.h2_bound,
        "gain_bound": res.design.get("gain_bound"),
        "channel_norms": res.design.get("channel_norms"),
        "method": res.method,
        "out": str(out),
        "conditioning": d["conditioning"],
        "designed_for": d["designed_for"],
        "notes": list(res.notes),
    }
    if red is not None:
        summary["reduced"] = {
            "order": red.order,
            "hinf_norm": red.hinf_norm,
            "norm_loss": red.norm_loss,
            "stable": red.stable,
        }
    return summary


def _h2_lines(res) -> list[str]:
    if res.method != "h2hinf":
        return []
    return [
        f"  H2 (wind torque -> pointing error): {res.h2_norm:.6g} arcsec (stationary analysis), "
        f"{res.h2_norm_continuous:.6g} (continuous), LMI bound {res.h2_bound:.6g}; "
        f"H-inf {res.hinf_norm:.6g} <= gamma_max {res.gamma_max:.6g}"
    ]


def cmd_tables(args: argparse.Namespace) -> int:
    """``lct-opt synth --tables``: the LMI results set (region costs, H2/H-inf under wind)."""
    from lct_opt.io.runfile import write_run_file
    from lct_opt.report.lmi import write_lmi_tables
    from lct_opt.studies.lmi import run_lmi_tables

    out = Path(args.out) if args.out else default_out("synth_lmi")
    tables = run_lmi_tables(
        load_model_arg(args), args.scenario or "v15-a6", args.samples, args.simulate
    )
    files = write_lmi_tables(tables, out)
    files.append(write_run_file(out, "synth --tables", tables.walls))
    emit({"files": [str(f) for f in files]}, args.json, "\n".join(f"wrote {f}" for f in files))
    return EXIT_OK


def cmd_synth(args: argparse.Namespace) -> int:
    from lct_opt.io.runfile import write_run_file
    from lct_opt.synth import plot_weights, reduce, synthesize
    from lct_opt.synth.weights import load_weights

    if args.tables:
        return cmd_tables(args)
    model = load_model_arg(args)
    weights = load_weights(args.weights)
    if args.method == "h2hinf":
        from lct_opt.studies.lmi import h2hinf_design

        res = h2hinf_design(_options(args), model, weights)
    else:
        res = synthesize(args.method, weights, _options(args), model=model)
    lines, red = [], None
    if args.reduce:
        red = reduce(res, args.reduce)
        lines.append(
            f"reduced to order {red.order}: closed-loop norm {red.hinf_norm:.6g} "
            f"(full {red.hinf_norm_full:.6g}, loss {red.norm_loss:.3g}), stable {red.stable}"
        )
    out = Path(args.out) if args.out else default_out(f"hinf_{args.method}.json")
    res.save(out)
    write_run_file(
        out.parent,
        f"synth --method {args.method}",
        {"solve": res.solve_time_s},
        name=f"run_{out.stem}.json",
    )
    if args.plot_weights:
        plot_weights(weights, args.plot_weights)
        lines.append(f"weights plot: {args.plot_weights}")
    summary = _summary(res, out, red)
    text = "\n".join(
        [
            f"H-inf ({res.method}): gamma {res.gamma:.6g} (optimal {res.gamma_opt:.6g}), "
            f"closed-loop norm {res.hinf_norm:.6g} (independent check), order {res.order}",
            f"  stable: design loop {res.stable}, unshifted plant {res.stable_true_plant}",
            *_h2_lines(res),
            f"  gain margin {summary['gain_margin']}, phase margin "
            f"{summary['phase_margin_deg']} deg, crossover {summary['crossover_rad_s']} rad/s",
            f"  solve time {res.solve_time_s:.3f} s; saved {out}",
            *[f"  note: {n}" for n in res.notes],
            *lines,
        ]
    )
    emit(summary, args.json, text)
    return EXIT_OK if res.stable_true_plant else EXIT_UNSTABLE_DESIGN


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "synth", help="H-inf mixed-sensitivity synthesis (Riccati or LMI), or H2/H-inf by LMIs"
    )
    add_model_options(p)
    p.add_argument(
        "--method",
        choices=["riccati", "lmi", "h2hinf"],
        default="riccati",
        help="SLICOT Riccati (SB10AD, shifted integrator); multi-objective LMIs (cvxpy + "
        "Clarabel, the true plant) minimising the H-inf norm (lmi) or the H2 norm from the "
        "wind torque to the pointing error under an H-inf bound (h2hinf)",
    )
    p.add_argument(
        "--weights",
        default=None,
        metavar="F",
        help="weights file (default: the paper's, shipped as hinf_weights)",
    )
    p.add_argument(
        "--out", default=None, metavar="F", help="controller file (default out/hinf_<method>.json)"
    )
    p.add_argument(
        "--reduce",
        type=nonneg_int,
        default=0,
        metavar="N",
        help="also report a balanced truncation to this order",
    )
    p.add_argument(
        "--backoff",
        type=positive_float,
        default=None,
        help="gamma back-off factor of the Riccati route (default 1.02)",
    )
    p.add_argument(
        "--time-limit", type=positive_float, default=None, metavar="S", help="solver time limit, s"
    )
    p.add_argument("--plot-weights", default=None, metavar="F.png", help="Bode plot of W1 and W3")
    _add_lmi_options(p)
    _add_table_options(p)
    p.set_defaults(func=cmd_synth)


def _add_lmi_options(p: argparse.ArgumentParser) -> None:
    """The LMI routes' requests."""
    p.add_argument(
        "--pole-region",
        default=None,
        metavar="SPEC",
        help="LMI routes: closed-loop poles in Re s <= -A, |s| <= R and a sector of half-angle "
        "DEG around the negative real axis: alpha=A,radius=R,sector=DEG (any subset)",
    )
    p.add_argument(
        "--gamma-max",
        type=float,
        default=None,
        metavar="G",
        help="lmi: an upper bound on gamma; h2hinf: the bound on the mixed-sensitivity norm "
        "(default 1.2 x the Riccati optimum)",
    )
    p.add_argument(
        "--gain-bound",
        default=None,
        metavar="K@W",
        help="LMI routes: |K S| <= about K V/deg above W rad/s, through a weighted "
        "measurement-noise channel (K@0: at every frequency)",
    )
    p.add_argument(
        "--scenario",
        default=None,
        metavar="S",
        help="h2hinf: the scenario whose wind shapes the design (default v15-a6)",
    )


def _add_table_options(p: argparse.ArgumentParser) -> None:
    """The results set of the LMI routes."""
    p.add_argument(
        "--tables",
        action="store_true",
        help="write the LMI results set under --out (default out/synth_lmi): the gamma cost "
        "of pole regions and the H2/H-inf controller's stationary RMS and Monte Carlo "
        "stability against P and the H-inf controllers, alone and inside DOB-CPC",
    )
    p.add_argument(
        "--samples",
        type=int,
        default=None,
        metavar="N",
        help="--tables: plants of the Monte Carlo (default: the shipped spec's)",
    )
    p.add_argument(
        "--simulate",
        action="store_true",
        help="--tables: also run the compiled simulator in the Monte Carlo (slow)",
    )
