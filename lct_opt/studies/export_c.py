"""Generated C99 for one step of the DOB-CPC controller, for the telescope's servo computer.

Owns the code generation (CasADi's C generator on the controller step with every gain baked
in as a constant), the wrapper with a caller-owned state struct, the replay driver and the
checks that refuse an unstable discretisation. Uses lct_opt.loop for the step itself,
so the C code and the simulator compute the same expressions.
"""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from lct_opt.io.atomic import atomic_write_text
from lct_opt.io.errors import LctOptError
from lct_opt.loop.inputs import LoopInputs
from lct_opt.loop.setup import ControllerSetup
from lct_opt.loop.simulator import linear_spectral_radius
from lct_opt.loop.step import controller_step_expr
from lct_opt.loop.structure import C_NAMES, Sampling
from lct_opt.model.params import ModelData
from lct_opt.model.scenario import Scenario
from lct_opt.studies.interop_files import safe_label

PREFIX = "lct_dobcpc"


class ExportError(LctOptError):
    """The controller cannot be exported as asked (for example, unstable at the rate)."""


@dataclass(frozen=True)
class ExportResult:
    """What ``export-c`` wrote.

    Attributes
    ----------
    out : Path
        Output folder.
    files : list of Path
    n_state : int
        Doubles in the state struct.
    state_bytes : int
        sizeof the state struct, bytes.
    work_bytes : int
        Stack work arrays of one step, bytes.
    rate_hz : float
        Controller rate, Hz.
    controller_spectral_radius : float
        Largest |eig| of the controller's own discrete dynamics.
    loop_spectral_radius : float
        Largest |eig| of the nominal closed loop over one controller period.
    """

    out: Path
    files: list[Path]
    n_state: int
    state_bytes: int
    work_bytes: int
    rate_hz: float
    controller_spectral_radius: float
    loop_spectral_radius: float


def controller_function(
    setup: ControllerSetup, inputs: LoopInputs, dt_c: float, name: str = f"{PREFIX}_core"
) -> ca.Function:
    """The exact controller step with all numbers baked in.

    ``f(state[n], meas[3], r) -> (u_c, state_next[n])``; meas are theta_A (rad), omega_A
    (rad/s), theta_m (rad); r is the reference, rad; u_c in V. With differenced rates the
    state ends with the previous encoder angle and omega_A is ignored.
    """
    st = setup.structure
    n_c = st.n_ctrl
    diff = st.sampling.diff_velocity
    n = n_c + int(diff)
    s = ca.SX.sym("state", n)
    meas = ca.SX.sym("meas", 3)
    r = ca.SX.sym("r")
    m = {k: ca.SX(ca.DM(v)) for k, v in inputs.mats.items()}
    c = ca.SX(ca.DM(inputs.c))
    c[C_NAMES.index("r")] = r
    if diff:
        omega = (meas[0] - s[n_c]) / dt_c
        y = ca.vertcat(meas[0], omega, meas[2])
    else:
        y = meas
    u, cs_next, _ = controller_step_expr(st, s[:n_c], y, m, c, dt_c, "exact")
    nxt = ca.vertcat(cs_next, meas[0]) if diff else cs_next
    return ca.Function(name, [s, meas, r], [u, nxt], ["state", "meas", "r"], ["u_c", "state_next"])


def controller_spectral_radius(setup: ControllerSetup, inputs: LoopInputs) -> float:
    """Largest |eig| of the controller's own discrete dynamics (H-inf, LQR-DOB inner loop,
    DOB, filter) in fine tracking."""
    mats = inputs.mats
    rho = []
    st = setup.structure
    if st.feedback == "ss":
        rho.append(np.max(np.abs(np.linalg.eigvals(mats["AK"]))))
    if st.feedforward:
        rho.append(np.max(np.abs(np.linalg.eigvals(mats["Agd"] - mats["Bgd"] @ mats["K1"]))))
    return float(max(rho)) if rho else 0.0


@dataclass(frozen=True)
class SampledSetup:
    """A controller set up at an export rate, with the checks every export makes.

    Attributes
    ----------
    setup : ControllerSetup
        The controller with its sampling at the rate (delay, encoders and differenced rate
        kept from the given setup).
    inputs : LoopInputs
        Its numbers on the scenario (feedback discretised at the controller step).
    dt_c : float
        Controller step, s.
    controller_spectral_radius : float
        Largest |eig| of the controller's own discrete dynamics.
    loop_spectral_radius : float
        Largest |eig| of the nominal closed loop over one controller period.
    """

    setup: ControllerSetup
    inputs: LoopInputs
    dt_c: float
    controller_spectral_radius: float
    loop_spectral_radius: float


def sampled_at_rate(
    setup: ControllerSetup, model: ModelData, scenario: Scenario, rate_hz: float
) -> SampledSetup:
    """``setup`` at ``rate_hz`` on ``scenario``'s plant step, checked for export.

    Raises
    ------
    ValueError
        When the controller period is not a whole number of plant steps.
    ExportError
        When the controller's own discrete dynamics or the nominal closed loop are unstable
        at that rate, naming which and by how much.
    """
    smp = dataclasses.replace(setup.structure.sampling, every=1)
    smp = Sampling.at_rate(
        rate_hz, scenario.dt, smp.delay, smp.bits_A, smp.bits_m, smp.diff_velocity
    )
    setup = dataclasses.replace(setup, structure=setup.structure.with_sampling(smp))
    dt_c = scenario.dt * smp.every
    inputs = setup.inputs(model, scenario)
    rho_c = controller_spectral_radius(setup, inputs)
    if rho_c >= 1.0:
        raise ExportError(
            f"the {setup.name} controller discretised at {rate_hz:g} Hz is unstable on its own "
            f"(spectral radius {rho_c:.6g} >= 1): raise the rate or retune (for LQR-DOB, a "
            "larger R slows its internal loop)"
        )
    rho_l = linear_spectral_radius(setup.structure, inputs, scenario.dt)
    if rho_l >= 1.0:
        raise ExportError(
            f"the nominal closed loop with the {setup.name} controller at {rate_hz:g} Hz is "
            f"unstable (spectral radius {rho_l:.6g} >= 1 over one controller period): raise "
            "the rate or retune the gains for it"
        )
    return SampledSetup(setup, inputs, dt_c, rho_c, rho_l)


HEADER = """\
/* {prefix}.h: one step of the LCT azimuth DOB-CPC controller ({controller}), generated by
 * lct-opt {version} from gain set {gains}.
 * Controller rate {rate_hz:g} Hz (step {dt_c:g} s). Model {model_hash12}.
 * C99, no heap, no mutable globals: the caller owns the state.
 */
#ifndef {guard}
#define {guard}

#define {PREFIX}_N_STATE {n}
#define {PREFIX}_RATE_HZ {rate_hz!r}
#define {PREFIX}_U_COM {u_com!r}

typedef struct {{
  double x[{PREFIX}_N_STATE];
}} {prefix}_state;

/* Zero state: antenna at rest, transient (P) mode. */
void {prefix}_init({prefix}_state *s);

/* One controller step.
 * theta_A: antenna azimuth encoder angle [rad]; omega_A: antenna rate [rad/s]{omega_note};
 * theta_m: motor encoder angle [rad]; ref: azimuth reference [rad].
 * Returns the command voltage u_c [V], saturated at +-{PREFIX}_U_COM. */
double {prefix}_step({prefix}_state *s, double theta_A, double omega_A, double theta_m,
                     double ref);

#endif
"""

WRAPPER = """\
/* {prefix}.c: the state-struct wrapper around the generated step ({prefix}_core.c). */
#include <string.h>
#include "{prefix}.h"
#include "{prefix}_core.h"

void {prefix}_init({prefix}_state *s) {{
  memset(s, 0, sizeof(*s));
}}

double {prefix}_step({prefix}_state *s, double theta_A, double omega_A, double theta_m,
                     double ref) {{
  const casadi_real meas[3] = {{theta_A, omega_A, theta_m}};
  const casadi_real r = ref;
  casadi_real u = 0.0;
  casadi_real next[{PREFIX}_N_STATE];
  const casadi_real *arg[{n_arg}];
  casadi_real *res[{n_res}];
  casadi_int iw[{n_iw}];
  casadi_real w[{n_w}];
  arg[0] = s->x;
  arg[1] = meas;
  arg[2] = &r;
  res[0] = &u;
  res[1] = next;
  {prefix}_core(arg, res, iw, w, 0);
  memcpy(s->x, next, sizeof(next));
  return u;
}}
"""

DRIVER = """\
/* {prefix}_replay.c: replays a CSV of controller inputs through {prefix}_step.
 * Input lines: theta_A,omega_A,theta_m,ref (rad, rad/s, rad, rad); a header line is
 * skipped. Output: one u_c [V] per line, printed with 17 significant digits. */
#include <stdio.h>
#include "{prefix}.h"

int main(int argc, char **argv) {{
  FILE *in = stdin;
  char line[512];
  {prefix}_state s;
  double a, w, m, r;
  if (argc > 1) {{
    in = fopen(argv[1], "r");
    if (!in) {{
      fprintf(stderr, "cannot open %s\\n", argv[1]);
      return 1;
    }}
  }}
  {prefix}_init(&s);
  while (fgets(line, sizeof line, in)) {{
    if (sscanf(line, "%lf,%lf,%lf,%lf", &a, &w, &m, &r) != 4) continue;
    printf("%.17g\\n", {prefix}_step(&s, a, w, m, r));
  }}
  if (in != stdin) fclose(in);
  return 0;
}}
"""

README = """\
# {prefix}: generated DOB-CPC controller step

Controller `{controller}` from gain set `{gains}`, at {rate_hz:g} Hz (step {dt_c:g} s),
model hash `{model_hash}`. Generated by lct-opt {version}.

Files: `{prefix}.h` (API), `{prefix}.c` (state-struct wrapper), `{prefix}_core.c/.h`
(the step, generated from the same CasADi expressions the simulator runs, every gain a
constant), `{prefix}_replay.c` (a CSV replay driver), `inputs.csv` and `expected_u.csv`
(a recorded closed-loop run and the Python controller's commands).

## Calling it

```c
#include "{prefix}.h"
{prefix}_state s;            /* caller-owned: {state_bytes} bytes, no heap, no globals */
{prefix}_init(&s);
/* every {dt_c:g} s: */
double u_c = {prefix}_step(&s, theta_A, omega_A, theta_m, ref);   /* V */
```

Inputs: antenna azimuth angle `theta_A` (rad), antenna rate `omega_A` (rad/s{omega_note}),
motor angle `theta_m` (rad, motor side), reference `ref` (rad). The command is saturated at
+-{u_com:g} V. One step uses about {work_bytes} bytes of stack for work arrays.

## Build and check

```sh
gcc -std=c99 -Wall -Werror -O2 {prefix}.c {prefix}_core.c {prefix}_replay.c -o replay -lm
./replay inputs.csv > u.csv    # compare with expected_u.csv
```
"""


def export_c(
    setup: ControllerSetup,
    model: ModelData,
    scenario: Scenario,
    rate_hz: float,
    out: str | Path,
    gains_label: str = "",
    record_seconds: float = 12.0,
    seed: int = 0,
) -> ExportResult:
    """Generate the C controller for ``setup`` at ``rate_hz``.

    Refuses (ExportError) when the controller's own discrete dynamics or the nominal closed
    loop are unstable at that rate, naming which and by how much.
    """
    out = Path(out)
    at = sampled_at_rate(setup, model, scenario, rate_hz)
    setup, inputs, dt_c = at.setup, at.inputs, at.dt_c
    rho_c, rho_l = at.controller_spectral_radius, at.loop_spectral_radius
    f = controller_function(setup, inputs, dt_c)
    out.mkdir(parents=True, exist_ok=True)
    gen = ca.CodeGenerator(f"{PREFIX}_core.c", {"with_header": True})
    gen.add(f)
    gen.generate(str(out) + "/")
    fmt = _template_fields(f, setup, model, inputs, rate_hz, dt_c, gains_label)
    files = [out / f"{PREFIX}_core.c", out / f"{PREFIX}_core.h"]
    files.append(atomic_write_text(out / f"{PREFIX}.h", HEADER.format(**fmt)))
    files.append(atomic_write_text(out / f"{PREFIX}.c", WRAPPER.format(**fmt)))
    files.append(atomic_write_text(out / f"{PREFIX}_replay.c", DRIVER.format(**fmt)))
    files.append(atomic_write_text(out / "README.md", README.format(**fmt)))
    files += _write_replay_data(out, setup, inputs, model, scenario, record_seconds, seed)
    n = fmt["n"]
    return ExportResult(out, files, n, 8 * n, fmt["work_bytes"], rate_hz, rho_c, rho_l)


def _template_fields(
    f: ca.Function,
    setup: ControllerSetup,
    model: ModelData,
    inputs: LoopInputs,
    rate_hz: float,
    dt_c: float,
    gains_label: str,
) -> dict[str, Any]:
    """The fields of the C and README templates: names, provenance, sizes (bytes)."""
    from lct_opt import __version__

    n_arg, n_res, n_iw, n_w = f.sz_arg(), f.sz_res(), f.sz_iw(), f.sz_w()
    n = f.size1_in(0)
    omega_note = (
        ", ignored: the rate is differenced from theta_A inside"
        if setup.structure.sampling.diff_velocity
        else ""
    )
    fmt: dict[str, Any] = {
        "prefix": PREFIX,
        "PREFIX": PREFIX.upper(),
        "guard": f"{PREFIX.upper()}_H",
        "controller": setup.name,
        "gains": safe_label(gains_label) if gains_label else "(in memory)",
        "version": __version__,
        "rate_hz": rate_hz,
        "dt_c": dt_c,
        "model_hash": model.hash,
        "model_hash12": model.hash[:12],
        "n": n,
        "u_com": float(inputs.c[C_NAMES.index("U_COM")]),
        "omega_note": omega_note,
        "n_arg": max(n_arg, 3),
        "n_res": max(n_res, 2),
        "n_iw": max(n_iw, 1),
        "n_w": max(n_w, 1),
    }
    work_bytes = 8 * (max(n_w, 1) + max(n_iw, 1) + n + 4) + 8 * (max(n_arg, 3) + max(n_res, 2))
    fmt.update(state_bytes=8 * n, work_bytes=work_bytes)
    return fmt


def _write_replay_data(
    out: Path,
    setup: ControllerSetup,
    inputs: LoopInputs,
    model: ModelData,
    scenario: Scenario,
    record_seconds: float,
    seed: int,
) -> list[Path]:
    """``inputs.csv`` (the measurements and the reference of a recorded run, rad and rad/s)
    and ``expected_u.csv`` (the Python controller's commands, V) for the replay check."""
    meas, u = record_run(setup, inputs, model, scenario, record_seconds, seed)
    r = float(inputs.c[C_NAMES.index("r")])
    rows = ["theta_A,omega_A,theta_m,ref"] + [f"{a!r},{w!r},{m!r},{r!r}" for a, w, m in meas]
    return [
        atomic_write_text(out / "inputs.csv", "\n".join(rows) + "\n"),
        atomic_write_text(out / "expected_u.csv", "\n".join(repr(float(x)) for x in u) + "\n"),
    ]


def record_run(
    setup: ControllerSetup,
    inputs: LoopInputs,
    model: ModelData,
    scenario: Scenario,
    seconds: float,
    seed: int = 0,
) -> tuple[list[tuple[float, float, float]], np.ndarray]:
    """A closed-loop run with the Python controller, logged at the controller's ticks.

    The plant is the one in ``inputs`` (``setup.structure.n_plant`` states, measured
    through ``inputs.mats["Cy"]``). Returns the measurements the controller received
    (encoder readings when quantised) and its commands, for a replay check of the generated
    code.

    Raises
    ------
    ValueError
        When ``inputs`` do not fit ``setup.structure``.
    """
    from lct_opt.loop.runs import wind_torque_batch
    from lct_opt.loop.step import _quantize

    st = setup.structure
    inputs.check(st)
    smp = st.sampling
    dt_c = scenario.dt * smp.every
    f = controller_function(setup, inputs, dt_c, name="lct_py_ctrl")
    Ad, Bu, Bw, Cy = (np.asarray(inputs.mats[k]) for k in ("Ad", "Bu", "Bw", "Cy"))
    W = wind_torque_batch(scenario, model, [seed])[0]
    n_ticks = int(round(seconds / dt_c))
    x = np.zeros(st.n_plant)
    s = np.zeros(f.size1_in(0))
    r = float(inputs.c[C_NAMES.index("r")])
    meas, us = [], []
    k = 0
    for _ in range(n_ticks):
        th_A, om_A, th_m = (float(v) for v in Cy @ x)
        qa = float(ca.DM(_quantize(ca.DM(th_A), smp.bits_A)))
        qm = float(ca.DM(_quantize(ca.DM(th_m), smp.bits_m)))
        y = (qa, om_A, qm)
        u, s_next = f(s, np.array(y), r)
        u = float(u)
        s = np.array(s_next).ravel()
        meas.append(y)
        us.append(u)
        for _ in range(smp.every):
            x = Ad @ x + Bu[:, 0] * u + Bw[:, 0] * W[k]
            k += 1
    return meas, np.array(us)


def build_and_replay(out: str | Path, cc: str | None = None) -> np.ndarray:
    """Compile the exported code with ``-std=c99 -Wall -Werror`` and replay inputs.csv.

    Returns the C controller's commands, V. Raises ExportError without a compiler.
    """
    out = Path(out)
    cc = cc or shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        raise ExportError("no C compiler found: install gcc (or set CC) to build the export")
    out = out.resolve()
    exe = out / "replay"
    srcs = [f"{PREFIX}.c", f"{PREFIX}_core.c", f"{PREFIX}_replay.c"]
    proc = subprocess.run(
        [cc, "-std=c99", "-Wall", "-Werror", "-O2", *srcs, "-o", str(exe), "-lm"],
        cwd=out,
        capture_output=True,
        text=True,
    )
    if proc.returncode != 0:
        raise ExportError(f"the generated C did not compile:\n{proc.stderr[-3000:]}")
    run = subprocess.run(
        [str(exe), "inputs.csv"], cwd=out, capture_output=True, text=True, check=True
    )
    return np.array([float(v) for v in run.stdout.split()])


def relative_error(u_c: np.ndarray, u_py: np.ndarray) -> float:
    """max_k |u_c - u_py| / max(|u_py|, 1e-9 V)."""
    den = np.maximum(np.abs(u_py), 1e-9)
    return float(np.max(np.abs(u_c - u_py) / den)) if len(u_py) else 0.0
