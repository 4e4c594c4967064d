"""``lct-opt synth``: H-inf mixed-sensitivity synthesis by the Riccati or the LMI route."""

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
    return opts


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


def cmd_synth(args: argparse.Namespace) -> int:
    from lct_opt.io.runfile import write_run_file
    from lct_opt.synth import plot_weights, reduce, synthesize
    from lct_opt.synth.weights import load_weights

    model = load_model_arg(args)
    weights = load_weights(args.weights)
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
    p = sub.add_parser("synth", help="H-inf mixed-sensitivity synthesis (Riccati or LMI)")
    add_model_options(p)
    p.add_argument(
        "--method",
        choices=["riccati", "lmi"],
        default="riccati",
        help="SLICOT Riccati (SB10AD) or bounded-real-lemma LMIs (cvxpy + Clarabel)",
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
    p.set_defaults(func=cmd_synth)
