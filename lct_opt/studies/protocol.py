"""The paper's protocol (seed §4.2 A): L, lambda and R tuned case by case, the rest held.

Owns the gain sets of the paper's experiment: Q = 15, k_b = k_f = 1 and delta_h = 0.1 deg for
every case (:data:`lct_opt.model.paper.PROTOCOL_FIXED`), and L2, lambda and R tuned per wind
case for H-inf+LQR-DOB and P+LQR-DOB by the shipped ``paper_protocol`` spec; P and H-inf alone
have nothing to tune. Must not judge claims or render.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from lct_opt.controllers.gains import GainSet, load_gains
from lct_opt.model.paper import PROTOCOL_FIXED
from lct_opt.model.params import ModelData
from lct_opt.model.scenario import Scenario, list_scenarios, load_scenario
from lct_opt.tuning.gainfile import GainSetFile
from lct_opt.tuning.run import TuneJob, TuneSummary, run_tune_jobs
from lct_opt.tuning.spec import TuningSpec, load_tuning_spec

PROTOCOL_SPEC = "paper_protocol"
"""The shipped tuning spec of the paper's protocol."""

TUNED_CONTROLLERS = ("p+lqrdob", "hinf+lqrdob")
"""The controllers whose parameters the paper tunes case by case."""


def protocol_base(base: GainSet | None = None) -> GainSet:
    """The gain set the protocol starts from: ``base`` with the paper's fixed values."""
    return (base or load_gains()).replace(**PROTOCOL_FIXED)


@dataclass(frozen=True)
class ProtocolSets:
    """The gain sets of the paper's protocol.

    Attributes
    ----------
    sets : dict
        (scenario, controller) to the tuned :class:`GainSetFile`.
    summaries : dict
        Controller to its tuning summary.
    spec : TuningSpec
    train_seeds : tuple of int
        The seeds the tuner saw (a comparison must not use them).
    """

    sets: dict[tuple[str, str], GainSetFile]
    summaries: dict[str, TuneSummary]
    spec: TuningSpec
    train_seeds: tuple[int, ...]

    def gains(self) -> dict[tuple[str, str], GainSet]:
        return {k: v.gains for k, v in self.sets.items()}


def tune_protocol(
    model: ModelData,
    out: str | Path,
    scenarios: Sequence[Scenario] | None = None,
    controllers: Sequence[str] = TUNED_CONTROLLERS,
    spec: TuningSpec | str | Path | None = None,
    base: GainSet | None = None,
    hinf=None,
    resume: bool = False,
    show_progress: bool = False,
    progress: Callable[[str], None] | None = None,
) -> ProtocolSets:
    """Tune every (scenario, controller) under the paper's protocol; write the gain sets.

    The sets go to ``<out>/gains_<controller>/<scenario>.json`` (``+`` written as ``_``)
    with their run files. Deterministic: the same model and spec give the same sets.
    """
    sp = spec if isinstance(spec, TuningSpec) else load_tuning_spec(spec or PROTOCOL_SPEC)
    scs = list(scenarios) if scenarios is not None else [load_scenario(n) for n in list_scenarios()]
    b = protocol_base(base)
    sets: dict[tuple[str, str], GainSetFile] = {}
    summaries: dict[str, TuneSummary] = {}
    for ctrl in controllers:
        if progress is not None:
            progress(ctrl)
        cspec = dataclasses.replace(sp, controller=ctrl)
        folder = Path(out) / f"gains_{ctrl.replace('+', '_')}"
        jobs = [TuneJob(sc.name, [sc]) for sc in scs]
        summary = run_tune_jobs(jobs, cspec, model, b, folder, hinf, resume, show_progress)
        summaries[ctrl] = summary
        for gs in summary.gain_sets:
            sets[(gs.scenarios[0], ctrl)] = gs
    return ProtocolSets(sets, summaries, sp, tuple(sp.train_seeds))
