"""The ``lct-opt`` entry point: the parser of every subcommand, and the process set-up.

Owns building the parser from the command modules (one per subcommand, each parsing only),
the process-wide settings a command line needs (single-threaded BLAS, logging to stderr),
and the safety net that turns any error into one line and a documented exit status. Must not
compute anything.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Sequence

from lct_opt.cli import (
    analyze,
    calibrate,
    compare,
    constraint_cost,
    embedded,
    export,
    export_fmu,
    export_mat,
    model,
    reconstruct,
    simulate,
    sweep,
    synth,
    tune,
    wind,
)
from lct_opt.cli.common import (
    EXIT_CODES,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_USAGE,
    add_quiet,
    positive_float,
)
from lct_opt.io import progress
from lct_opt.io.errors import LctOptError

COMMANDS = (
    model,
    wind,
    simulate,
    synth,
    tune,
    compare,
    calibrate,
    reconstruct,
    export,
    export_mat,
    export_fmu,
    embedded,
    analyze,
    constraint_cost,
    sweep,
)
"""The command modules, in the order ``lct-opt --help`` lists them."""


def build_parser() -> argparse.ArgumentParser:
    """The ``lct-opt`` parser with every subcommand."""
    ap = argparse.ArgumentParser(
        prog="lct-opt",
        description="Pointing control of the Leighton Chajnantor Telescope: model, "
        "synthesise, simulate, tune.",
        epilog="exit status: " + "; ".join(f"{code} {what}" for code, what in EXIT_CODES.items()),
    )
    ap.add_argument(
        "--debug", action="store_true", help="on an internal error, print the full traceback"
    )
    ap.add_argument(
        "--max-memory",
        type=positive_float,
        default=None,
        metavar="GIB",
        help="refuse work estimated to need more memory than this, GiB (default "
        "$LCT_OPT_MAX_MEMORY, else half of this machine's memory)",
    )
    sub = ap.add_subparsers(dest="command", required=True)
    for mod in COMMANDS:
        mod.register(sub)
    add_quiet(ap)
    return ap


def configure_process(quiet: bool = False) -> None:
    """What a command-line process needs: BLAS single-threaded (the toolbox works on small
    matrices, and threaded BLAS changes round-off from run to run) and log lines on stderr
    (warnings and errors only when ``quiet``)."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
    logging.basicConfig(
        level=logging.WARNING if quiet else logging.INFO,
        format="lct-opt: %(message)s",
        stream=sys.stderr,
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``lct-opt``; returns the exit status (see :data:`lct_opt.cli.common.EXIT_CODES`)."""
    args = build_parser().parse_args(argv)
    quiet = bool(getattr(args, "quiet", False))
    configure_process(quiet)
    if args.max_memory is not None:
        from lct_opt.io.limits import MEMORY_ENV

        os.environ[MEMORY_ENV] = repr(args.max_memory)  # workers inherit it
    try:
        with progress.quiet(quiet):
            return int(args.func(args))
    except LctOptError as exc:
        print(f"lct-opt: error: {exc}", file=sys.stderr)
        return int(getattr(exc, "exit_code", EXIT_USAGE))
    except KeyboardInterrupt:
        print("lct-opt: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # the safety net: one line, the traceback only when asked
        if args.debug:
            raise
        print(
            f"lct-opt: internal error: {type(exc).__name__}: {exc} (run again with --debug "
            "for the traceback, and report it)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
