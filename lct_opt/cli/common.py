"""What every ``lct-opt`` subcommand shares: exit codes, output folders, common options.

Owns the exit-code table, the default output folder, the options that mean the same in every
command (``--model``, ``--calibration``, ``--json``, the sampled-data options) and strict JSON
printing. Must not compute anything.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from lct_opt.io.errors import LctOptError, OutputBusyError, ResourceLimitError

EXIT_OK = 0
"""Success."""
EXIT_USAGE = 2
"""Bad input: a malformed file, an unknown name or a bad option (the message names the file,
the field and the fix); argparse uses it too."""
EXIT_DIVERGED = 3
"""``simulate``: at least one run diverged or its loop is linearly unstable."""
EXIT_UNSTABLE_DESIGN = 4
"""``synth``: the controller does not stabilise the true (unshifted) plant."""
EXIT_INFEASIBLE = 5
"""``tune``: no candidate satisfied the spec's hard constraints."""
EXIT_REFUSED = 6
"""``export-c``, ``export-mat``, ``export-fmu``: the export was refused (unstable at that
rate; ``export-fmu`` also without gcc or off x86-64 Linux)."""
EXIT_TOO_BIG = ResourceLimitError.exit_code
"""The run would need more memory than the limit (``--max-memory``, ``$LCT_OPT_MAX_MEMORY``)
or a delay line longer than the limit; refused before anything is allocated."""
EXIT_INTERNAL = 70
"""An internal error (a bug): one line, and the traceback under ``--debug``."""
EXIT_BUSY = OutputBusyError.exit_code
"""``tune``, ``sweep``: another run holds the lock on the same ``--out`` (``--wait`` queues)."""
EXIT_INTERRUPTED = 130
"""Interrupted (Ctrl-C); resumable work is checkpointed."""

EXIT_CODES = {
    EXIT_OK: "success",
    EXIT_USAGE: "bad input or options (the message names the file, the field and the fix)",
    EXIT_DIVERGED: "simulate: a run diverged or its tracking loop is linearly unstable",
    EXIT_UNSTABLE_DESIGN: "synth: the controller does not stabilise the true plant",
    EXIT_INFEASIBLE: "tune: no point satisfies the hard constraints",
    EXIT_REFUSED: "export-c/-mat/-fmu: export refused (unstable at that rate, or no gcc)",
    EXIT_TOO_BIG: "refused before allocating: above the memory or delay limit (--max-memory)",
    EXIT_INTERNAL: "internal error (a bug; --debug prints the traceback)",
    EXIT_BUSY: "tune/sweep: another run is writing into the same --out (--wait queues)",
    EXIT_INTERRUPTED: "interrupted; resume with the same command",
}
"""Every exit status of ``lct-opt``, as the README's table lists them."""

OUT_ROOT = Path("out")
"""Default root of every command's outputs: ``./out/<command>`` under the working directory,
never inside the installed package or a committed folder."""


def default_out(*parts: str) -> Path:
    """The default output path of a command, under :data:`OUT_ROOT`."""
    return OUT_ROOT.joinpath(*parts)


def emit(obj: Any, as_json: bool, text: str) -> None:
    """Print ``text``, or ``obj`` as strict JSON (non-finite numbers as null)."""
    from lct_opt.io.atomic import dumps

    print(dumps(obj) if as_json else text)


QUIET_HELP = (
    "no progress on stderr: no bars, stage lines, compilation notes or log lines (errors "
    "still go there; --json output on stdout is unaffected)"
)
"""Help text of ``--quiet``."""


def add_quiet(ap: argparse.ArgumentParser) -> None:
    """``--quiet`` on ``ap`` and on every subcommand under it, nested ones included.

    The top-level parser defaults it to False; subcommands leave it unset unless given
    (``argparse.SUPPRESS``), so ``lct-opt --quiet tune`` and ``lct-opt tune --quiet`` both
    work.
    """
    ap.add_argument("--quiet", action="store_true", default=False, help=QUIET_HELP)
    _add_quiet_below(ap)


def _add_quiet_below(ap: argparse.ArgumentParser) -> None:
    for action in ap._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                if not any("--quiet" in a.option_strings for a in sub._actions):
                    sub.add_argument(
                        "--quiet", action="store_true", default=argparse.SUPPRESS, help=QUIET_HELP
                    )
                _add_quiet_below(sub)


def add_model_options(p: argparse.ArgumentParser, json_help: str = "print one JSON object") -> None:
    """``--model``, ``--calibration`` and ``--json``."""
    p.add_argument(
        "--model",
        default=None,
        metavar="F",
        help="model data file (default: the shipped reconstruction of the LCT azimuth axis)",
    )
    p.add_argument(
        "--calibration",
        default=None,
        metavar="F",
        help="calibration file of the wind constants (default: $LCT_OPT_CALIBRATION, else the "
        "shipped calibration with the shipped model); 'none' for the physical constants",
    )
    p.add_argument("--json", action="store_true", help=json_help)


def load_model_arg(args: argparse.Namespace):
    """The model the options name."""
    from lct_opt.model.params import load_model

    cal = getattr(args, "calibration", None)
    if cal is None:
        return load_model(args.model)
    return load_model(args.model, calibration=False if cal == "none" else cal)


def add_sampling(p: argparse.ArgumentParser) -> None:
    """The sampled-data controller options."""
    g = p.add_argument_group("sampled-data controller (default: ideal, at the plant step)")
    g.add_argument(
        "--rate",
        type=positive_float,
        default=None,
        metavar="HZ",
        help="controller rate, Hz (must divide the plant rate)",
    )
    g.add_argument(
        "--delay",
        type=delay_periods,
        default=0,
        metavar="N",
        help="measurement delay, controller periods",
    )
    g.add_argument(
        "--bits-A",
        type=nonneg_int,
        default=0,
        metavar="B",
        help="antenna encoder bits per revolution (0: ideal)",
    )
    g.add_argument(
        "--bits-m",
        type=nonneg_int,
        default=0,
        metavar="B",
        help="motor encoder bits per revolution (0: ideal)",
    )
    g.add_argument(
        "--diff-velocity", action="store_true", help="antenna rate from differenced encoder angles"
    )


def sampling_from(args: argparse.Namespace, dt: float, default=None):
    """The :class:`~lct_opt.loop.structure.Sampling` the options name, or ``default``."""
    from lct_opt.loop.structure import Sampling

    if (
        args.rate is None
        and not args.delay
        and not args.bits_A
        and not args.bits_m
        and not args.diff_velocity
    ):
        return default
    try:
        return Sampling.at_rate(
            args.rate, dt, args.delay, args.bits_A, args.bits_m, args.diff_velocity
        )
    except ValueError as exc:
        raise LctOptError(f"--rate/--delay/--bits: {exc}") from exc


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    try:
        val = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if val < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text}")
    return val


def nonneg_int(text: str) -> int:
    """An argparse type: an integer >= 0."""
    try:
        val = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if val < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text}")
    return val


def seed_list(text: str) -> tuple[int, ...]:
    """An argparse type: run seeds as a range ``100-163``, a list ``100,105,110`` or one seed."""
    from lct_opt.io.seeds import parse_seeds

    try:
        return parse_seeds(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0."""
    try:
        val = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not 0 < val < float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text}")
    return val


def delay_periods(text: str) -> int:
    """An argparse type: a measurement delay, 0 to the delay limit (controller periods)."""
    from lct_opt.io.limits import DELAY_ENV, max_delay

    val = nonneg_int(text)
    limit = max_delay()
    if val > limit:
        raise argparse.ArgumentTypeError(
            f"{val} controller periods is above the delay limit of {limit} (each period adds "
            f"three states to the compiled loop); give a delay <= {limit}, or raise ${DELAY_ENV}"
        )
    return val


def add_cluster_options(p: argparse.ArgumentParser) -> None:
    """``--cluster`` and its security: ``--insecure``, the TLS files, ``--connect-timeout``."""
    from lct_opt.parallel.executors import DEFAULT_CONNECT_TIMEOUT_S

    p.add_argument(
        "--cluster",
        default=None,
        metavar="ADDR",
        help="Dask scheduler address, tls://host:8786 (with --tls-*) or tcp://host:8786 (with "
        "--insecure); whoever runs that scheduler can run code in this process (default: a "
        "LocalCluster on 127.0.0.1 with TLS)",
    )
    p.add_argument(
        "--insecure",
        action="store_true",
        help="allow plain TCP: a LocalCluster without TLS (any local user could then run code "
        "in its workers), or a tcp:// --cluster",
    )
    p.add_argument("--tls-ca-file", default=None, metavar="F", help="CA certificate (PEM)")
    p.add_argument("--tls-cert", default=None, metavar="F", help="client certificate (PEM)")
    p.add_argument("--tls-key", default=None, metavar="F", help="client private key (PEM)")
    p.add_argument(
        "--connect-timeout",
        type=positive_float,
        default=DEFAULT_CONNECT_TIMEOUT_S,
        metavar="S",
        help=f"seconds to wait for --cluster (default {DEFAULT_CONNECT_TIMEOUT_S:g})",
    )


def executor_options(args: argparse.Namespace, kind: str, workers: int, **kw: Any):
    """The :class:`~lct_opt.parallel.executors.ExecutorOptions` of the cluster options.

    Raises
    ------
    LctOptError
        For a plain ``tcp://`` cluster without ``--insecure``, TLS files without a
        ``tls://`` cluster, or a TLS file that does not exist.
    """
    from lct_opt.parallel.executors import ExecutorOptions, TlsFiles

    addr = args.cluster
    files = (args.tls_ca_file, args.tls_cert, args.tls_key)
    if addr is not None and not addr.startswith("tls://") and not args.insecure:
        raise LctOptError(
            f"--cluster {addr}: a plain TCP scheduler lets anyone on the network read the "
            "work and run code in this process. Fix: use tls://... with --tls-ca-file, "
            "--tls-cert and --tls-key, or pass --insecure on a network you trust"
        )
    tls = None
    if any(files):
        if addr is None or not addr.startswith("tls://"):
            raise LctOptError("--tls-*: the TLS files need a --cluster tls://host:port address")
        if not (args.tls_ca_file and args.tls_cert):
            raise LctOptError("--tls-*: give both --tls-ca-file and --tls-cert (and --tls-key)")
        for opt, f in zip(("--tls-ca-file", "--tls-cert", "--tls-key"), files, strict=True):
            if f is not None and not Path(f).is_file():
                raise LctOptError(f"{opt} {f}: no such file. Fix: give the PEM file's path")
        tls = TlsFiles(args.tls_ca_file, args.tls_cert, args.tls_key)
    return ExecutorOptions(
        kind=kind,
        workers=workers,
        cluster=addr,
        insecure=args.insecure,
        tls=tls,
        connect_timeout=args.connect_timeout,
        **kw,
    )
