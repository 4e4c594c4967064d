"""``lct-opt calibrate``: fit the wind constants k_T and L_u to the paper's published RMS."""

from __future__ import annotations

import argparse
from pathlib import Path

from lct_opt.cli.common import EXIT_OK, default_out, emit, positive_int
from lct_opt.controllers.catalog import CONTROLLER_NAMES


def _lines(res, spec, rounds: int, path: Path | None) -> list[str]:
    lines = [
        f"calibrated k_T = {res.k_T:.5g} N m s^2/m^2 (physical {res.k_T_physical:.5g})",
        f"calibrated L_u = {res.L_u:.5g} m (physical {res.L_u_physical:.5g})",
    ]
    lines += [
        f"  {n}: {res.achieved[n]:.4f} arcsec (paper {t:.4f})" for n, t in res.targets.items()
    ]
    lines.append(
        f"max relative residual {res.residual:.2e}; converged: {res.converged}; {res.wall_s:.1f} s"
    )
    if spec is not None:
        lines.append(f"DOB-CPC gains tuned inside the fit ({rounds} rounds, spec {spec.path})")
    if not res.converged:
        lines.append(
            "the paper's two values are NOT both reproduced: the file holds the least-squares "
            "compromise (see max relative residual)"
        )
    if path is None:
        lines.append("dry run: nothing written")
    else:
        lines.append(
            f"wrote {path}; apply it with --calibration {path} or LCT_OPT_CALIBRATION={path}"
        )
    return lines


def cmd_calibrate(args: argparse.Namespace) -> int:
    from lct_opt.controllers.gains import load_gains
    from lct_opt.io.progress import Stages
    from lct_opt.model.params import load_model
    from lct_opt.tuning.calibrate import calibrate, write_calibration
    from lct_opt.tuning.spec import load_tuning_spec

    model = load_model(args.model, calibration=False)
    spec = load_tuning_spec(args.spec) if args.tune else None
    with Stages("calibrate", {}, "eval") as bars:

        def report(info: dict) -> None:
            best = info.get("best")
            shown = f'best {best:.4f}" (exact)' if isinstance(best, float) and best == best else ""
            bars.report(info["stage"], int(info.get("evals", 0)), shown)

        res = calibrate(
            model,
            args.controller,
            load_gains(args.gains),
            list(range(args.seeds)),
            hinf=args.hinf,
            tune_spec=spec,
            rounds=args.rounds,
            progress=report,
        )
    path = None
    if not args.dry_run:
        path = Path(args.out) if args.out else default_out("calibration.toml")
        write_calibration(res, model, path)
    d = {k: getattr(res, k) for k in res.__dataclass_fields__}
    d["written"] = None if path is None else str(path)
    emit(d, args.json, "\n".join(_lines(res, spec, args.rounds, path)))
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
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
        "--seeds",
        type=positive_int,
        default=8,
        metavar="K",
        help="wind seeds 0..K-1 per target case (default 8)",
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
        help="tune the DOB-CPC gains of both target cases inside the fit",
    )
    p.add_argument("--spec", default=None, metavar="F", help="tuning spec for --tune")
    p.add_argument("--rounds", type=positive_int, default=2, help="tune/fit rounds with --tune")
    p.set_defaults(func=cmd_calibrate)
