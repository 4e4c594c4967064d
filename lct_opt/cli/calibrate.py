"""``lct-opt calibrate``: fit the wind constants k_T and L_u to the paper's published RMS."""

from __future__ import annotations

import argparse
from pathlib import Path

from lct_opt.cli.common import EXIT_OK, default_out, emit, positive_int, seed_list
from lct_opt.controllers.catalog import CONTROLLER_NAMES


def _lines(res, spec, rounds: int, path: Path | None) -> list[str]:
    from lct_opt.io.seeds import seed_text

    lines = [
        f"calibrated k_T = {res.k_T:.5g} N m s^2/m^2 (physical {res.k_T_physical:.5g})",
        f"calibrated L_u = {res.L_u:.5g} m (physical {res.L_u_physical:.5g})",
    ]
    if res.admittance_area is not None:
        lines.append(
            f"calibrated admittance area = {res.admittance_area:.4g} m^2 "
            f"(geometric {res.area_physical:.4g})"
        )
    lines.append(f"expected RMS over seeds {seed_text(res.report_seeds)} (never fitted):")
    lines += [
        f"  {t.scenario}: {t.mean:.4f} arcsec (paper {t.target:.4f}, {100 * t.residual:+.1f} %); "
        f"single windows {t.p10:.3f}..{t.p90:.3f} (10th-90th percentile), "
        f"{t.lo:.3f}..{t.hi:.3f} (min-max); stationary {t.stationary:.4f}"
        for t in res.targets
    ]
    rs = res.ratio_spread
    lines.append(
        f"ratio RMS(20, 10)/RMS(15, 6) of single windows: mean {rs['mean']:.3f}; "
        f"{100 * rs['fraction_at_or_above_paper']:.1f} % of pairs reach the paper's "
        f"{rs['paper']:.3f}"
    )
    lines.append(
        f"max relative residual {res.residual:.2e}; converged (within 5 %): {res.converged}; "
        f"{res.wall_s:.1f} s"
    )
    if spec is not None:
        lines.append(f"DOB-CPC tuned inside the fit ({rounds} rounds, spec {spec.path.name})")
    if not res.converged:
        lines.append(
            "the paper's two values are NOT both met in expectation: the file holds the "
            "least-squares compromise (see max relative residual)"
        )
    if path is None:
        lines.append("dry run: nothing written")
    else:
        lines.append(
            f"wrote {path}; apply it with --calibration {path} or LCT_OPT_CALIBRATION={path}"
        )
    return lines


def cmd_calibrate(args: argparse.Namespace) -> int:
    import dataclasses

    from lct_opt.controllers.gains import load_gains
    from lct_opt.io.progress import Stages
    from lct_opt.io.runfile import write_run_file
    from lct_opt.model.params import load_model
    from lct_opt.tuning.calibrate import calibrate, write_calibration
    from lct_opt.tuning.spec import load_tuning_spec

    model = load_model(args.model, calibration=False)
    spec = load_tuning_spec(args.spec or "paper_protocol") if args.tune else None
    with Stages("calibrate", {}, "eval") as bars:

        def report(info: dict) -> None:
            best = info.get("best")
            shown = f'best {best:.4f}" (exact)' if isinstance(best, float) and best == best else ""
            bars.report(info["stage"], int(info.get("evals", 0)), shown)

        res = calibrate(
            model,
            args.controller,
            load_gains(args.gains),
            hinf=args.hinf,
            tune_spec=spec,
            rounds=args.rounds,
            fit_L_u=args.fit_L_u,
            fit_area=args.fit_area,
            fit_seeds=args.fit_seeds,
            report_seeds=args.report_seeds,
            progress=report,
        )
    path = None
    if not args.dry_run:
        path = Path(args.out) if args.out else default_out("calibration.toml")
        write_calibration(res, model, path)
        write_run_file(
            path.parent, "calibrate", {"calibrate": res.wall_s}, name=f"run_{path.stem}.json"
        )
    d = dataclasses.asdict(res)
    d["residual"] = res.residual
    d["written"] = None if path is None else str(path)
    emit(d, args.json, "\n".join(_lines(res, spec, args.rounds, path)))
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    from lct_opt.io.seeds import seed_text
    from lct_opt.model.calibration import FIT_SEEDS, REPORT_SEEDS

    p = sub.add_parser("calibrate", help="fit k_T and L_u to the paper's published RMS")
    p.add_argument(
        "--model",
        default=None,
        metavar="F",
        help="model data file to calibrate (default: the shipped one, uncalibrated)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--controller",
        default="hinf+lqrdob",
        choices=CONTROLLER_NAMES,
        help="controller whose RMS is fitted (default hinf+lqrdob, as Table 5)",
    )
    p.add_argument(
        "--fit-L-u",
        action="store_true",
        help="also fit the Davenport length scale (it barely moves the ratio of the two "
        "targets, so by default it stays the model file's)",
    )
    p.add_argument(
        "--fit-area",
        action="store_true",
        help="also fit the admittance area, within 30 %% of the geometric area",
    )
    p.add_argument(
        "--gains",
        default=None,
        metavar="F",
        help="gain set, TOML (default: the shipped default_gains)",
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
        metavar="F",
        help="calibration file to write (default out/calibration.toml); never the shipped one",
    )
    p.add_argument("--dry-run", action="store_true", help="fit and report; write nothing")
    p.add_argument(
        "--tune",
        action="store_true",
        help="tune L2, lambda and R of both target cases inside the fit (the paper's protocol)",
    )
    p.add_argument(
        "--spec",
        default=None,
        metavar="F",
        help="tuning spec for --tune (default: the shipped paper_protocol)",
    )
    p.add_argument("--rounds", type=positive_int, default=2, help="tune/fit rounds with --tune")
    p.add_argument(
        "--fit-seeds",
        type=seed_list,
        default=FIT_SEEDS,
        metavar="SEEDS",
        help=f"seeds of the simulated correction (default {seed_text(FIT_SEEDS)})",
    )
    p.add_argument(
        "--report-seeds",
        type=seed_list,
        default=REPORT_SEEDS,
        metavar="SEEDS",
        help="seeds of the reported expectations, disjoint from --fit-seeds "
        f"(default {seed_text(REPORT_SEEDS)})",
    )
    p.set_defaults(func=cmd_calibrate)
