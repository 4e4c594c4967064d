"""``lct-opt tune``: tune the DOB-CPC gains per wind scenario, or one set for all winds."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from lct_opt.cli.common import (
    EXIT_INFEASIBLE,
    EXIT_INTERRUPTED,
    EXIT_OK,
    add_model_options,
    default_out,
    emit,
    load_model_arg,
)


def _jobs(args: argparse.Namespace):
    from lct_opt.model.scenario import list_scenarios, load_scenario
    from lct_opt.tuning.run import TuneJob

    if args.robust:
        return [TuneJob("robust", [load_scenario(n) for n in list_scenarios()], robust=True)]
    if args.all:
        return [TuneJob(n, [load_scenario(n)]) for n in list_scenarios()]
    sc = load_scenario(args.scenario)
    return [TuneJob(sc.name, [sc])]


def _constraint_lines(summary) -> list[str]:
    """Per gain set: its co-tuned weights and H-inf gain against K_p, and how its hard
    constraints hold (which are active)."""
    lines = []
    for gs in summary.gain_sets:
        co = gs.provenance.optimizer.get("cotuned_hinf") or {}
        if co.get("weights"):
            w = ", ".join(f"{k} {v:.4g}" for k, v in co["weights"].items())
            g = co.get("hinf_gain_V_per_deg", {})
            lines.append(
                f"{', '.join(gs.scenarios)}: weights {w}; H-inf gain "
                f"{g.get('at_0.1_rad_s', float('nan')):.3g} V/deg at 0.1 rad/s, "
                f"{g.get('at_1_rad_s', float('nan')):.3g} at 1 rad/s (K_p "
                f"{co.get('K_p_V_per_deg', float('nan')):g} V/deg)"
            )
        rep = gs.provenance.constraints.get("report") if gs.provenance.constraints else None
        if not rep:
            continue
        holds = ", ".join(
            f"{c['name']} {c['nominal_value']:.4g}"
            + ("" if c["ensemble_worst"] is None else f" (ensemble {c['ensemble_worst']:.4g})")
            + f" slack {c['slack']:.3g} {c['unit']}"
            for c in rep["checks"]
        )
        active = ", ".join(rep["active"]) or "none"
        lines.append(f"{', '.join(gs.scenarios)}: active {active}; {holds}")
    return lines


def _text(summary, files: list[Path]) -> str:
    from lct_opt.report.tuning import summary_markdown

    cons = _constraint_lines(summary)
    return "\n".join(
        [summary_markdown(summary)]
        + (["", "weights and hard constraints:"] + [f"  {c}" for c in cons] if cons else [])
        + ["", f"wall time {summary.wall_s:.1f} s; wrote:"]
        + [f"  {f}" for f in files]
    )


def _pareto(args: argparse.Namespace, spec, model, base, out: Path) -> int:
    """``--pareto``: trace the fronts, write pareto.json, the CSV files and the PNG."""
    from lct_opt.report.sweep.pareto import PARETO_FIGURE, fig_pareto
    from lct_opt.tuning.pareto import trace_pareto

    front = trace_pareto(spec, model, base, out, hinf=args.hinf, show_progress=not args.json)
    png = fig_pareto(front, out / PARETO_FIGURE)
    files = [out / "pareto.json", png]
    files += [out / n for n in ("pareto_modulus.csv", "pareto_bits.csv") if (out / n).is_file()]
    lines = [
        f"{p.axis} {p.value:g}: "
        + (
            f'objective {p.objective:.4g}", held-out {p.heldout:.4g}", modulus margin '
            f"{p.modulus_margin:.3f}"
            if p.feasible
            else f"no feasible point ({p.message})"
        )
        for p in front.points
    ]
    doc = {"points": [p.to_dict() for p in front.points], "files": [str(f) for f in files]}
    emit(doc, args.json, "\n".join(lines + ["wrote:"] + [f"  {f}" for f in files]))
    return EXIT_OK


def cmd_tune(args: argparse.Namespace) -> int:
    import dataclasses

    from lct_opt.controllers.gains import load_gains
    from lct_opt.io.outlock import locked_output
    from lct_opt.report.tuning import write_summary
    from lct_opt.tuning.constraint_report import InfeasibleError
    from lct_opt.tuning.run import run_tune_jobs
    from lct_opt.tuning.spec import load_tuning_spec

    model = load_model_arg(args)
    spec = load_tuning_spec(args.spec)
    if args.no_constraints:
        spec = dataclasses.replace(spec, constraints=None)
    base = load_gains(args.gains)
    out = Path(args.out) if args.out else default_out("gains")
    jobs = _jobs(args)
    with locked_output(out, wait=args.wait):
        try:
            if args.pareto:
                return _pareto(args, spec, model, base, out)
            summary = run_tune_jobs(
                jobs,
                spec,
                model,
                base,
                out,
                hinf=args.hinf,
                resume=args.resume,
                show_progress=True,
            )
        except InfeasibleError as exc:
            print(f"lct-opt: {exc}", file=sys.stderr)
            return EXIT_INFEASIBLE
        except KeyboardInterrupt:
            print(
                "lct-opt: interrupted; the optimiser state is checkpointed under "
                f"{out / '.checkpoints'}; continue with the same command and --resume",
                file=sys.stderr,
            )
            return EXIT_INTERRUPTED
        files = list(summary.files)
        if len(summary.rows) > 1:
            files += write_summary(summary, out)
    doc = {
        "rows": [
            {**r.__dict__, "change_pct": r.change_pct, "meets_3": r.meets} for r in summary.rows
        ],
        "files": [str(f) for f in files],
        "wall_s": summary.wall_s,
    }
    emit(doc, args.json, _text(summary, files))
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("tune", help="tune the DOB-CPC gains against RMS pointing error")
    add_model_options(p)
    p.add_argument(
        "--scenario",
        default="v15-a6",
        metavar="S",
        help="the scenario to tune for (name or file; default v15-a6)",
    )
    p.add_argument("--all", action="store_true", help="tune each of the nine scenarios")
    p.add_argument(
        "--robust",
        action="store_true",
        help="one gain set for all nine winds (min-max over scenarios)",
    )
    p.add_argument(
        "--spec",
        default=None,
        metavar="F",
        help="tuning spec, a file or a shipped name (default dob_cpc; also "
        "dob_cpc_p for P+LQR-DOB)",
    )
    p.add_argument(
        "--gains",
        default=None,
        metavar="F",
        help="starting gain set, TOML (default: the shipped default_gains)",
    )
    p.add_argument(
        "--hinf",
        default=None,
        metavar="F",
        help="H-inf controller file (default: the one designed for the model)",
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="output folder for the gain sets (default out/gains)",
    )
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint")
    p.add_argument(
        "--wait",
        action="store_true",
        help="wait for another run writing into the same --out instead of refusing",
    )
    p.add_argument(
        "--pareto",
        action="store_true",
        help="trace RMS (mean over the nine winds) against the modulus margin and against "
        "the encoder bits (the spec's [pareto] table); writes pareto.json, CSV and a PNG to --out",
    )
    p.add_argument(
        "--no-constraints",
        action="store_true",
        help="drop the spec's [constraints] table (the unconstrained twin of a constrained spec)",
    )
    p.set_defaults(func=cmd_tune)
