"""``lct-opt reconstruct``: the study that chooses the drive numbers the paper lost."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from lct_opt.cli.common import EXIT_OK, default_out, emit, seed_list


def cmd_reconstruct(args: argparse.Namespace) -> int:

    from lct_opt.io.runfile import write_run_file
    from lct_opt.model.params import load_model
    from lct_opt.report.reconstruction import reconstruction_markdown, write_reconstruction
    from lct_opt.studies.reconstruction import run_reconstruction

    t0 = time.perf_counter()
    model = load_model(args.model, calibration=False)
    out = Path(args.out) if args.out else default_out("reconstruction")
    seeds = list(args.seeds)
    results = run_reconstruction(model, out / "tuned", seeds, fit_area=args.fit_area)
    files = write_reconstruction(results, seeds, out)
    files.append(write_run_file(out, "reconstruct", {"total": time.perf_counter() - t0}))
    emit(
        {"files": [str(f) for f in files]},
        args.json,
        reconstruction_markdown(results, seeds) + "\nwrote:\n" + "\n".join(f"  {f}" for f in files),
    )
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("reconstruct", help="re-derive the lost drive numbers (K_p, K_amp, U_COM)")
    p.add_argument(
        "--model",
        default=None,
        metavar="F",
        help="base model file, uncalibrated (default: the shipped one)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--seeds",
        type=seed_list,
        default=seed_list("100-131"),
        metavar="SEEDS",
        help="held-out seeds of each comparison (default 100-131)",
    )
    p.add_argument(
        "--fit-area",
        action="store_true",
        help="also fit the admittance area (within 30 %% of the geometric area)",
    )
    p.add_argument(
        "--out", default=None, metavar="DIR", help="output folder (default out/reconstruction)"
    )
    p.set_defaults(func=cmd_reconstruct)
