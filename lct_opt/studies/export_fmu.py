"""The DOB-CPC controller step as an FMI 2.0 co-simulation FMU, for a co-simulation testbed.

Owns the model description, the gcc build of the linux64 binary, and the ``.fmu`` archive
(``modelDescription.xml``, ``binaries/linux64/<id>.so``, ``sources/``, ``documentation/``
with a recorded closed-loop replay), written atomically. Must not generate the controller
step (that is :mod:`lct_opt.studies.export_c`, so the FMU runs the very code ``export-c``
writes) or hold the wrapper's C (:mod:`lct_opt.studies.fmu_c`).
"""

from __future__ import annotations

import hashlib
import io
import platform
import shutil
import subprocess
import sys
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

from lct_opt.loop.setup import ControllerSetup
from lct_opt.loop.structure import C_NAMES
from lct_opt.model.params import ModelData
from lct_opt.model.scenario import Scenario
from lct_opt.studies import fmi2_decl, fmu_c
from lct_opt.studies.export_c import (
    PREFIX,
    ExportError,
    controller_function,
    export_c,
    sampled_at_rate,
)
from lct_opt.studies.interop_files import atomic_write_bytes, check_identifier, safe_label

PLATFORM = "linux64"
"""The one binary platform the FMU carries (FMI 2.0's name for x86-64 Linux)."""


@dataclass(frozen=True)
class FmuVariable:
    """One scalar variable of the model description.

    Attributes
    ----------
    name : str
    unit : str
        One of the units the model description defines (``rad``, ``rad/s``, ``V``).
    causality : str
        ``input`` or ``output``.
    description : str
    """

    name: str
    unit: str
    causality: str
    description: str


def fmu_variables(diff_velocity: bool = False, u_com: float = 10.0) -> tuple[FmuVariable, ...]:
    """The variables in value-reference order (0 to 4), as the controller step takes them.

    Parameters
    ----------
    diff_velocity : bool
        The step differences theta_A for the rate, so omega_A is ignored.
    u_com : float
        Saturation of the command, V.
    """
    rate = "ignored: the step differences theta_A" if diff_velocity else "antenna azimuth rate"
    return (
        FmuVariable("theta_A", "rad", "input", "antenna azimuth encoder angle"),
        FmuVariable("omega_A", "rad/s", "input", rate),
        FmuVariable("theta_m", "rad", "input", "motor encoder angle, motor side"),
        FmuVariable("ref", "rad", "input", "azimuth reference"),
        FmuVariable("u_c", "V", "output", f"command voltage, saturated at +-{u_com:g} V"),
    )


UNITS = {
    "rad": ({"rad": "1"}, ("deg", "57.29577951308232")),
    "rad/s": ({"s": "-1", "rad": "1"}, ("deg/s", "57.29577951308232")),
    "V": ({"kg": "1", "m": "2", "s": "-3", "A": "-1"}, None),
}
"""Unit definitions: SI base-unit exponents and a display unit (name, factor)."""

SOURCES = (
    f"{PREFIX}_core.c",
    f"{PREFIX}_core.h",
    f"{PREFIX}.c",
    f"{PREFIX}.h",
    fmu_c.WRAPPER_FILE,
    fmi2_decl.DECL_FILE,
)
"""Files under ``sources/``; the ``.c`` among them are the ones to compile."""


@dataclass(frozen=True)
class FmuExportResult:
    """What ``export-fmu`` wrote.

    Attributes
    ----------
    path : Path
        The ``.fmu`` file.
    model_identifier : str
    guid : str
    controller : str
    rate_hz : float
        Controller rate, Hz.
    period : float
        Controller period, s: every communication step is a whole number of them.
    members : tuple of str
        The archive's files.
    direct_dependencies : tuple of str
        Inputs the output depends on at the same tick (the model structure's dependencies).
    replay_steps : int
        Controller periods of the recorded replay under ``documentation/replay/``.
    controller_spectral_radius, loop_spectral_radius : float
        As for ``export-c``.
    """

    path: Path
    model_identifier: str
    guid: str
    controller: str
    rate_hz: float
    period: float
    members: tuple[str, ...]
    direct_dependencies: tuple[str, ...]
    replay_steps: int
    controller_spectral_radius: float
    loop_spectral_radius: float


def find_gcc() -> str | None:
    """The gcc the binary is built with, or None."""
    return shutil.which("gcc")


def check_build_host(gcc: str | None) -> str:
    """The gcc to use, when this machine can build a linux64 FMU binary.

    Raises
    ------
    ExportError
        Without gcc, or on another platform than x86-64 Linux.
    """
    if gcc is None:
        raise ExportError(
            "no gcc found: the FMU carries a linux64 binary built with gcc; install gcc "
            "(for example `apt-get install gcc`) and run the export again, or use "
            "`lct-opt export-c` for the C sources alone"
        )
    if sys.platform != "linux" or platform.machine().lower() not in ("x86_64", "amd64"):
        raise ExportError(
            f"the FMU's binary is built for {PLATFORM} (x86-64 Linux); this machine is "
            f"{sys.platform} {platform.machine()}: run the export there, or use `lct-opt "
            "export-c` for the C sources"
        )
    return gcc


def direct_dependencies(setup: ControllerSetup, inputs, dt_c: float) -> tuple[int, ...]:
    """Indices (into :func:`fmu_variables`) of the inputs the command depends on within a tick:
    the structural Jacobian of the CasADi step (theta_A and ref for every controller here)."""
    f = controller_function(setup, inputs, dt_c)
    meas = f.jac_sparsity(0, 1)
    ref = f.jac_sparsity(0, 2)
    deps = [i for i in range(3) if meas.has_nz(0, i)]
    if ref.nnz():
        deps.append(3)
    return tuple(deps)


def _guid(identifier: str, period: float, sources: dict[str, bytes]) -> str:
    h = hashlib.sha256(f"{identifier}\n{period.hex()}\n".encode())
    for name in sorted(sources):
        h.update(name.encode() + b"\0" + sources[name] + b"\0")
    return "{" + str(uuid.UUID(bytes=h.digest()[:16], version=5)) + "}"


def model_description(
    identifier: str,
    guid: str,
    description: str,
    period: float,
    deps: tuple[int, ...],
    stop_time: float,
    variables: tuple[FmuVariable, ...],
) -> bytes:
    """The ``modelDescription.xml`` of the FMU (UTF-8; every text escaped by ElementTree).

    Parameters
    ----------
    identifier : str
        Model identifier (checked by :func:`check_identifier`).
    guid : str
    description : str
    period : float
        Controller period, s (the default experiment's step).
    deps : tuple of int
        Indices into ``variables`` of the output's direct dependencies.
    stop_time : float
        The default experiment's end, s.
    variables : tuple of FmuVariable
        In value-reference order, the output last (see :func:`fmu_variables`).
    """
    from lct_opt import __version__

    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "2.0",
            "modelName": identifier,
            "guid": guid,
            "description": description,
            "generationTool": f"lct-opt {__version__}",
            "variableNamingConvention": "flat",
        },
    )
    _co_simulation(root, identifier)
    _units_and_logging(root)
    ET.SubElement(
        root,
        "DefaultExperiment",
        {"startTime": "0.0", "stopTime": repr(float(stop_time)), "stepSize": repr(period)},
    )
    _variables(root, variables, deps)
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


CAPABILITIES = {
    "needsExecutionTool": "false",
    "canHandleVariableCommunicationStepSize": "true",
    "canInterpolateInputs": "false",
    "maxOutputDerivativeOrder": "0",
    "canRunAsynchronuously": "false",
    "canBeInstantiatedOnlyOncePerProcess": "false",
    "canNotUseMemoryManagementFunctions": "false",
    "canGetAndSetFMUstate": "false",
    "canSerializeFMUstate": "false",
    "providesDirectionalDerivative": "false",
}
"""The co-simulation capability flags: any whole number of periods per step, no input
interpolation, no state saving, several instances per process (no globals)."""


def _co_simulation(root: ET.Element, identifier: str) -> None:
    cs = ET.SubElement(root, "CoSimulation", {"modelIdentifier": identifier, **CAPABILITIES})
    files = ET.SubElement(cs, "SourceFiles")
    for name in SOURCES:
        if name.endswith(".c"):
            ET.SubElement(files, "File", {"name": name})


def _units_and_logging(root: ET.Element) -> None:
    units = ET.SubElement(root, "UnitDefinitions")
    for name, (base, display) in UNITS.items():
        u = ET.SubElement(units, "Unit", {"name": name})
        ET.SubElement(u, "BaseUnit", base)
        if display is not None:
            ET.SubElement(u, "DisplayUnit", {"name": display[0], "factor": display[1]})
    cats = ET.SubElement(root, "LogCategories")
    for name, what in (
        ("logStatusError", "errors: refused steps and calls"),
        ("logStatusWarning", "warnings"),
        ("logAll", "other messages, with debug logging on"),
    ):
        ET.SubElement(cats, "Category", {"name": name, "description": what})


def _variables(root: ET.Element, variables: tuple[FmuVariable, ...], deps: tuple[int, ...]) -> None:
    """ModelVariables (inputs continuous with start 0, the output discrete and calculated)
    and ModelStructure (the output, with its direct dependencies)."""
    mv = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(variables):
        attrs = {
            "name": v.name,
            "valueReference": str(vr),
            "description": v.description,
            "causality": v.causality,
            "variability": "continuous" if v.causality == "input" else "discrete",
        }
        if v.causality == "output":
            attrs["initial"] = "calculated"
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        real = {"unit": v.unit}
        display = UNITS[v.unit][1]
        if display is not None:
            real["displayUnit"] = display[0]
        if v.causality == "input":
            real["start"] = "0.0"
        ET.SubElement(sv, "Real", real)
    ms = ET.SubElement(root, "ModelStructure")
    unknown = {"index": str(len(variables)), "dependencies": " ".join(str(i + 1) for i in deps)}
    for tag in ("Outputs", "InitialUnknowns"):
        ET.SubElement(ET.SubElement(ms, tag), "Unknown", unknown)


def build_binary(src: Path, identifier: str, gcc: str) -> bytes:
    """Compile the sources in ``src`` into the FMU's shared library; returns its bytes.

    Warnings are errors (``-Wall -Werror``, and ``-Wextra -pedantic`` for the wrapper); the
    library exports the FMI functions only (``-fvisibility=hidden``) and resolves every
    symbol at link time (``-z defs``). Floating-point contraction is off, so the binary
    computes the step's expressions in the same order as the Python controller.

    Raises
    ------
    ExportError
        When a compilation or the link fails, with the compiler's message.
    """
    common = ["-std=c99", "-O2", "-fPIC", "-fvisibility=hidden", "-ffp-contract=off"]
    common += ["-Wall", "-Werror", f"-D{fmi2_decl.OWN_DECLARATIONS}"]
    objects = []
    for name in SOURCES:
        if not name.endswith(".c"):
            continue
        extra = ["-Wextra", "-pedantic"] if name == fmu_c.WRAPPER_FILE else []
        obj = name[:-2] + ".o"
        _run([gcc, *common, *extra, "-c", name, "-o", obj], src)
        objects.append(obj)
    lib = f"{identifier}.so"
    _run([gcc, "-shared", "-Wl,-z,defs", "-o", lib, *objects, "-lm"], src)
    return (src / lib).read_bytes()


def _run(cmd: list[str], cwd: Path) -> None:
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise ExportError(
            f"building the FMU binary failed ({' '.join(cmd[1:])}):\n{proc.stderr[-3000:]}"
        )


def fmu_archive(members: dict[str, bytes]) -> bytes:
    """The ``.fmu`` zip of ``members`` (archive path to bytes), in a fixed order with fixed
    timestamps, so the same inputs give the same archive."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(members):
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.endswith(".so") else 0o644) << 16
            zf.writestr(info, members[name])
    return buf.getvalue()


@dataclass(frozen=True)
class _Built:
    """The FMU's files as built in a scratch folder (none of them an output yet)."""

    guid: str
    sources: dict[str, bytes]
    binary: bytes
    replay: dict[str, bytes]
    c_readme: bytes


def _build(
    setup: ControllerSetup,
    model: ModelData,
    scenario: Scenario,
    rate_hz: float,
    period: float,
    label: str,
    identifier: str,
    gcc: str,
    record_seconds: float,
    seed: int,
) -> _Built:
    """Generate the step with ``export-c`` in a scratch folder, add the wrapper (ticking
    every ``period`` s) with the GUID of the sources, and build the binary there."""
    with tempfile.TemporaryDirectory(prefix="lct_fmu_") as tmp:
        src = Path(tmp)
        export_c(setup, model, scenario, rate_hz, src, label, record_seconds, seed)
        sources = {n: (src / n).read_bytes() for n in SOURCES[:4]}
        sources[fmi2_decl.DECL_FILE] = fmi2_decl.DECLARATIONS.encode()
        guid = _guid(identifier, period, sources)
        sources[fmu_c.WRAPPER_FILE] = fmu_c.wrapper_source(guid, period).encode()
        for name, data in sources.items():
            (src / name).write_bytes(data)
        binary = build_binary(src, identifier, gcc)
        replay = {n: (src / n).read_bytes() for n in ("inputs.csv", "expected_u.csv")}
        return _Built(guid, sources, binary, replay, (src / "README.md").read_bytes())


README = """\
# {identifier}: FMI 2.0 co-simulation FMU of the LCT azimuth controller

Controller `{controller}` from gain set `{gains}`, ticking every {period!r} s ({rate_hz:g} Hz).
Generated by lct-opt {version}; the step is the C of `lct-opt export-c` (see `c_step.md`).

Inputs: `theta_A` (rad), `omega_A` (rad/s), `theta_m` (rad), `ref` (rad). Output: `u_c` (V).

- The controller ticks at the start time and every period after it. At a tick, `u_c` is the
  command computed from the inputs set at that tick (it depends directly on {deps}): set the
  inputs, then read `u_c`, then call `fmi2DoStep`. A master that reads `u_c` after a step
  and before it sets the new inputs (as `fmpy.simulate_fmu` does) reads the command of the
  new tick on the previous inputs.
- `fmi2DoStep(t, h)` runs the ticks in [t, t + h) on the inputs last set, held. `h` must be a
  whole number of periods (within {tol:g} of a period) and `t` the FMU's time; otherwise it
  returns `fmi2Error` and logs why (category `logStatusError`).
- `replay/inputs.csv` holds a recorded closed-loop run at the controller's ticks and
  `replay/expected_u.csv` the Python controller's command at each: stepping the FMU one period
  at a time over them reproduces the commands.
- `sources/` builds the binary again: compile the `.c` files against the standard
  `fmi2Functions.h`, or with `-D{own}` against the declarations in `{decl}`.
"""


README_CONSTANTS = {
    "tol": fmu_c.STEP_TOLERANCE,
    "own": fmi2_decl.OWN_DECLARATIONS,
    "decl": fmi2_decl.DECL_FILE,
}


def export_fmu(
    setup: ControllerSetup,
    model: ModelData,
    scenario: Scenario,
    rate_hz: float,
    out: str | Path,
    gains_label: str = "",
    model_identifier: str = PREFIX,
    record_seconds: float = 12.0,
    seed: int = 0,
) -> FmuExportResult:
    """Write ``setup`` at ``rate_hz`` as the co-simulation FMU ``out``.

    Parameters
    ----------
    setup, model, scenario, rate_hz
        As for :func:`lct_opt.studies.export_c.export_c`.
    out : str or Path
        The ``.fmu`` file, written atomically.
    gains_label : str
        The gain set's name, recorded in the FMU (restricted to a safe character set).
    model_identifier : str
        The FMU's model identifier and binary name (see :data:`interop_files.IDENTIFIER`).
    record_seconds : float
        Length of the recorded replay, s.
    seed : int
        Wind seed of the replay.

    Raises
    ------
    LctOptError
        For a model identifier outside the safe set.
    ExportError
        Without gcc, on another platform than linux64, when the controller or the nominal
        loop is unstable at the rate, or when the build fails.
    """
    from lct_opt import __version__

    identifier = check_identifier(model_identifier)
    gcc = check_build_host(find_gcc())
    label = safe_label(gains_label or "in_memory")
    at = sampled_at_rate(setup, model, scenario, rate_hz)
    deps = direct_dependencies(at.setup, at.inputs, at.dt_c)
    u_com = float(at.inputs.c[C_NAMES.index("U_COM")])
    variables = fmu_variables(at.setup.structure.sampling.diff_velocity, u_com)
    built = _build(
        setup, model, scenario, rate_hz, at.dt_c, label, identifier, gcc, record_seconds, seed
    )
    steps = built.replay["expected_u.csv"].count(b"\n")
    description = (
        f"LCT azimuth DOB-CPC controller {setup.name}, gain set {label}, {rate_hz:g} Hz, "
        f"model {model.hash[:12]}"
    )
    members = {f"sources/{n}": b for n, b in built.sources.items()}
    members[f"binaries/{PLATFORM}/{identifier}.so"] = built.binary
    members["modelDescription.xml"] = model_description(
        identifier, built.guid, description, at.dt_c, deps, steps * at.dt_c, variables
    )
    members["documentation/c_step.md"] = built.c_readme
    members.update({f"documentation/replay/{n}": b for n, b in built.replay.items()})
    members["documentation/README.md"] = README.format(
        identifier=identifier,
        controller=setup.name,
        gains=label,
        period=at.dt_c,
        rate_hz=rate_hz,
        version=__version__,
        deps=" and ".join(variables[i].name for i in deps),
        **README_CONSTANTS,
    ).encode()
    path = atomic_write_bytes(Path(out), fmu_archive(members))
    return FmuExportResult(
        path,
        identifier,
        built.guid,
        setup.name,
        float(rate_hz),
        at.dt_c,
        tuple(sorted(members)),
        tuple(variables[i].name for i in deps),
        steps,
        at.controller_spectral_radius,
        at.loop_spectral_radius,
    )
