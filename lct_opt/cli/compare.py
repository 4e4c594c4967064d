"""``lct-opt compare``: the paper's four controllers on its nine winds, table and verdicts."""

from __future__ import annotations

import argparse
from pathlib import Path

from lct_opt.cli.common import (
    EXIT_OK,
    add_model_options,
    add_sampling,
    default_out,
    emit,
    load_model_arg,
    sampling_from,
    seed_list,
)
from lct_opt.io.errors import LctOptError

PROTOCOLS = ("fixed", "paper")
"""``fixed``: one gain set for every cell; ``paper``: L, lambda and R tuned case by case with
the rest held (seed §4.2 A)."""


def _gains(args: argparse.Namespace, model, out: Path):
    """(gains for run_comparison, base gain set, training seeds to refuse, provenance)."""
    from lct_opt.controllers.gains import load_gains
    from lct_opt.io.resources import display_path
    from lct_opt.studies.compare import tuned_gains
    from lct_opt.studies.protocol import protocol_base, tune_protocol
    from lct_opt.tuning.sources import tuned_sets

    base = load_gains(args.gains)
    if args.protocol == "paper":
        sets = tune_protocol(model, out, hinf=args.hinf, show_progress=not args.json)
        files = [display_path(gs.path) for gs in sets.sets.values() if gs.path is not None]
        prov = {
            "protocol": "paper",
            "protocol_spec": display_path(sets.spec.path),
            "tuned_gain_sets": files,
        }
        return sets.gains(), protocol_base(base), set(sets.train_seeds), prov
    if args.tuned:
        gains, used = tuned_gains(args.tuned, model, base)
        found = tuned_sets(args.tuned, model).values()
        train = {s for lg in found if lg.file is not None for s in lg.file.train_seeds}
        return gains, base, train, {"protocol": "tuned", "tuned_gain_sets": used}
    return base, base, set(), {"protocol": "fixed"}


def _seeds(args: argparse.Namespace, train: set[int]) -> list[int]:
    from lct_opt.tuning.spec import load_tuning_spec

    seeds = list(args.seeds) if args.seeds else list(load_tuning_spec().heldout_seeds)
    seen = sorted(set(seeds) & train)
    if seen:
        raise LctOptError(
            f"--seeds: {seen} are training seeds of the gain sets compared (the tuner saw "
            f"{sorted(train)}); use held-out seeds, for example --seeds 100-163"
        )
    return seeds


def cmd_compare(args: argparse.Namespace) -> int:
    from lct_opt.io.progress import note, progress_bar
    from lct_opt.io.runfile import write_run_file
    from lct_opt.report.compare import (
        claims_text,
        error_trace_figures,
        step_response_figure,
        table_markdown,
        write_comparison,
    )
    from lct_opt.studies.claims import hinf_context, judge_claims
    from lct_opt.studies.compare import error_traces, run_comparison, step_traces

    model = load_model_arg(args)
    out = Path(args.out) if args.out else default_out("compare")
    gains, base, train, prov = _gains(args, model, out)
    seeds = _seeds(args, train)
    with progress_bar(total=36, desc="compare", unit="cell") as bar:
        cmp = run_comparison(
            model,
            gains,
            seeds,
            hinf=args.hinf,
            progress=lambda done, total: bar.update(1),
            sampling=sampling_from(args, 1e-3),
        )
    cmp.provenance.update(prov)
    claims = judge_claims(cmp, hinf_context(model, args.hinf))
    files = write_comparison(cmp, claims, out)
    if not args.no_figures:
        note(f"drawing the error traces and step responses under {out}")
        files += error_trace_figures(error_traces(model, gains, seeds[0], args.hinf), out)
        files.append(step_response_figure(step_traces(model, base, seeds[0], args.hinf), out))
    files.append(write_run_file(out, f"compare --protocol {args.protocol}", {"grid": cmp.wall_s}))
    text = "\n".join(
        [
            table_markdown(cmp),
            claims_text(claims),
            "",
            f"{len(seeds)} held-out seed(s), 9 x 4 grid in {cmp.wall_s:.1f} s; wrote:",
        ]
        + [f"  {f}" for f in files]
    )
    emit({**cmp.to_dict(), "files": [str(f) for f in files]}, args.json, text)
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("compare", help="the paper's 4-controller x 9-wind comparison")
    add_model_options(p)
    p.add_argument(
        "--protocol",
        choices=PROTOCOLS,
        default="fixed",
        help="fixed: one gain set for every cell (default); paper: L, lambda and R tuned "
        "case by case with Q = 15, k_b = k_f = 1, delta_h = 0.1 held (seed §4.2 A)",
    )
    p.add_argument(
        "--seeds",
        type=seed_list,
        default=None,
        metavar="SEEDS",
        help="run seeds: a range 100-163, a list 100,101 or one seed (default: the tuning "
        "spec's held-out seeds 100-107); training seeds are refused",
    )
    p.add_argument("--out", default=None, metavar="DIR", help="output folder (default out/compare)")
    p.add_argument(
        "--gains",
        default=None,
        metavar="F",
        help="base gain set, TOML (default: the shipped default_gains)",
    )
    p.add_argument(
        "--hinf",
        default=None,
        metavar="F",
        help="H-inf controller file (default: the one designed for the model)",
    )
    p.add_argument("--no-figures", action="store_true", help="tables and verdicts only")
    p.add_argument(
        "--tuned",
        nargs="+",
        default=None,
        metavar="DIR",
        help="use the tuned JSON gain sets in these folders, case by case (the "
        "seven-parameter tuning: beyond the paper)",
    )
    add_sampling(p)
    p.set_defaults(func=cmd_compare)
