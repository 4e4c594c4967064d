"""Side-by-side timing of the P closed loop: compiled CasADi, a NumPy loop, python-control.

All three run the same saturated P loop (seed §4.1, K_p from the model file) on the same 20 s
torque record (1 ms step, 20000 steps, the deterministic disturbance of tests/reference.py)
with the same convention: x_k at t_k = k dt, u_k from x_k, T_d[k] held over the step, exact
zero-order hold of the plant.

(a) ``lct_opt.loop.simulator.Simulator.raw`` after a warm-up call (the set-up, which compiles or
    loads the cached shared object, and the first call are timed separately);
(b) the plain per-step NumPy loop ``tests.reference.simulate_p``;
(c) ``control.input_output_response`` on a discrete-time ``control.interconnect`` of two
    ``control.nlsys`` blocks, the plant ZOH model and the saturated P controller.

Run from anywhere::

    python benchmarks/bench_simulator.py            # human-readable table
    python benchmarks/bench_simulator.py --json     # the same numbers as JSON
    python benchmarks/bench_simulator.py --cold     # compile into a fresh cache first

Machines are shared and noisy: the figures quoted are medians over repeats.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import control
import numpy as np

from lct_opt.controllers.gains import GainSet
from lct_opt.loop.inputs import loop_inputs
from lct_opt.loop.simulator import Simulator
from lct_opt.loop.structure import YI, LoopStructure
from lct_opt.model.params import load_model
from lct_opt.model.plant import RAD2ARCSEC

REPO_ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO_ROOT))  # for the shared NumPy reference in tests/reference.py

from tests import reference as ref  # noqa: E402

DT = 1e-3
"""Step, s."""
N_STEPS = 20000
"""Steps of the 20 s horizon."""
STEP_DEG = 10.0
"""Reference step, deg."""
TARGET_COMPILED_S = 5e-3
"""Target: compiled run of 20 s in at most 5 ms."""
TARGET_SPEEDUP = 100.0
"""Target: compiled at least 100x faster than control.input_output_response."""


def _timed(fn: Callable[[], np.ndarray], repeats: int) -> tuple[list[float], np.ndarray]:
    """Call ``fn`` ``repeats`` times; wall times (s) and the last result."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    assert out is not None
    return times, out


def control_closed_loop(
    plant: ref.DiscretePlant, K_p: float, r_rad: float
) -> control.InterconnectedSystem:
    """The P loop as a discrete-time interconnection of two ``control.nlsys`` blocks.

    Parameters
    ----------
    plant : reference.DiscretePlant
        ZOH plant at the step ``plant.dt`` (s).
    K_p : float
        Gain, V/deg.
    r_rad : float
        Reference, rad.

    Returns
    -------
    control.InterconnectedSystem
        Input T_d (N m), output theta_A (rad), 7 states.
    """
    Ad, Bu, Bw, C, U = plant.Ad, plant.Bu, plant.Bw, plant.C, plant.U_COM

    def plant_update(t, x, u, params):
        return Ad @ x + Bu * u[0] + Bw * u[1]

    def plant_output(t, x, u, params):
        return np.array([C @ x])

    def p_output(t, x, u, params):
        return np.array([ref.saturate(ref.p_law((r_rad - u[0]) * ref.RAD2DEG, K_p), U)])

    zoh_plant = control.nlsys(
        plant_update,
        plant_output,
        inputs=["u_c", "T_d"],
        outputs=["theta_A"],
        states=7,
        dt=plant.dt,
        name="plant",
    )
    p_ctrl = control.nlsys(
        None, p_output, inputs=["theta_A"], outputs=["u_c"], dt=plant.dt, name="p"
    )
    return control.interconnect(
        [zoh_plant, p_ctrl],
        inplist=["plant.T_d"],
        inputs=["T_d"],
        outlist=["plant.theta_A"],
        outputs=["theta_A"],
        name="p_loop",
    )


def run(repeats: tuple[int, int, int]) -> dict:
    """Time the three implementations; medians in s, differences in rad and arcsec.

    Parameters
    ----------
    repeats : tuple of int
        Repeats for (compiled, NumPy, python-control).
    """
    model = load_model()
    structure = LoopStructure.for_controller("p")
    T_d = ref.disturbance(N_STEPS, DT, seed=7, scale=3000.0)
    r_rad = math.radians(STEP_DEG)
    t_grid = np.arange(N_STEPS) * DT

    # (a) compiled: set-up (compile or cache load), first call, then the timed calls.
    t0 = time.perf_counter()
    sim = Simulator(structure, DT, N_STEPS)
    setup_s = time.perf_counter() - t0
    inputs = loop_inputs(structure, model, GainSet(), DT, STEP_DEG)
    t0 = time.perf_counter()
    sim.raw(inputs, T_d)
    first_call_s = time.perf_counter() - t0
    t_comp, Y = _timed(lambda: sim.raw(inputs, T_d), repeats[0])
    theta_comp = Y[YI["theta_A"]]

    # (b) NumPy per-step loop (discretisation done once, outside the timing).
    dplant = ref.DiscretePlant.from_params(model.plant, DT)
    t_np, theta_np = _timed(lambda: ref.simulate_p(dplant, model.K_p, r_rad, T_d), repeats[1])

    # (c) python-control nonlinear discrete-time interconnection.
    loop = control_closed_loop(dplant, model.K_p, r_rad)
    U = T_d.reshape(1, -1)

    def pc() -> np.ndarray:
        resp = control.input_output_response(loop, t_grid, U, X0=np.zeros(7), squeeze=False)
        return np.asarray(resp.outputs)[0]

    t_pc, theta_pc = _timed(pc, repeats[2])

    med = {
        "compiled": statistics.median(t_comp),
        "numpy": statistics.median(t_np),
        "python_control": statistics.median(t_pc),
    }
    diffs = {
        "compiled_vs_numpy": float(np.max(np.abs(theta_comp - theta_np))),
        "compiled_vs_python_control": float(np.max(np.abs(theta_comp - theta_pc))),
        "numpy_vs_python_control": float(np.max(np.abs(theta_np - theta_pc))),
    }
    ok_time = med["compiled"] <= TARGET_COMPILED_S
    speedup = med["python_control"] / med["compiled"]
    ok_speed = speedup >= TARGET_SPEEDUP
    return {
        "n_steps": N_STEPS,
        "dt_s": DT,
        "horizon_s": N_STEPS * DT,
        "repeats": {
            "compiled": repeats[0],
            "numpy": repeats[1],
            "python_control": repeats[2],
        },
        "compiled_setup_s": setup_s,
        "compiled_first_call_s": first_call_s,
        "median_s": med,
        "min_s": {
            "compiled": min(t_comp),
            "numpy": min(t_np),
            "python_control": min(t_pc),
        },
        "ns_per_step": {k: v / N_STEPS * 1e9 for k, v in med.items()},
        "ratio": {
            "numpy_over_compiled": med["numpy"] / med["compiled"],
            "python_control_over_compiled": speedup,
        },
        "max_abs_diff_theta_A_rad": diffs,
        "max_abs_diff_theta_A_arcsec": {k: v * RAD2ARCSEC for k, v in diffs.items()},
        "targets": {
            "compiled_max_s": TARGET_COMPILED_S,
            "min_speedup_vs_python_control": TARGET_SPEEDUP,
            "compiled_time_ok": ok_time,
            "speedup_ok": ok_speed,
            "pass": ok_time and ok_speed,
        },
        "versions": {
            "python": sys.version.split()[0],
            "numpy": np.__version__,
            "control": control.__version__,
        },
    }


def report(res: dict) -> str:
    """Human-readable table of :func:`run`'s result."""
    med, ns, rep = res["median_s"], res["ns_per_step"], res["repeats"]
    rows = [
        ("compiled (Simulator.raw)", "compiled"),
        ("NumPy per-step loop", "numpy"),
        ("control.input_output_response", "python_control"),
    ]
    lines = [
        f"P closed loop, {res['horizon_s']:g} s at {res['dt_s'] * 1e3:g} ms "
        f"({res['n_steps']} steps), same torque record",
        f"compiled set-up (compile or cache load): {res['compiled_setup_s'] * 1e3:.1f} ms; "
        f"first call: {res['compiled_first_call_s'] * 1e3:.2f} ms",
        "",
        f"{'implementation':34s} {'runs':>5s} {'median':>12s} {'ns/step':>10s}",
    ]
    for label, key in rows:
        lines.append(f"{label:34s} {rep[key]:5d} {med[key] * 1e3:9.3f} ms {ns[key]:10.1f}")
    ratio = res["ratio"]
    lines += [
        "",
        f"numpy / compiled:          {ratio['numpy_over_compiled']:8.1f}x",
        f"python-control / compiled: {ratio['python_control_over_compiled']:8.1f}x",
        "",
        "max |difference| in theta_A:",
    ]
    rad, asec = res["max_abs_diff_theta_A_rad"], res["max_abs_diff_theta_A_arcsec"]
    for key in rad:
        lines.append(f"  {key:28s} {rad[key]:.3e} rad  {asec[key]:.3e} arcsec")
    tg = res["targets"]
    verdict = "PASS" if tg["pass"] else "FAIL"
    lines += [
        "",
        f"{verdict}: compiled {med['compiled'] * 1e3:.3f} ms (target <= "
        f"{tg['compiled_max_s'] * 1e3:g} ms: {'ok' if tg['compiled_time_ok'] else 'no'}), "
        f"{ratio['python_control_over_compiled']:.0f}x faster than input_output_response "
        f"(target >= {tg['min_speedup_vs_python_control']:g}x: "
        f"{'ok' if tg['speedup_ok'] else 'no'})",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Command line entry; returns the exit code (0 whatever the verdict)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--json", action="store_true", help="print the numbers as JSON")
    ap.add_argument(
        "--repeats",
        type=int,
        nargs=3,
        default=(30, 5, 3),
        metavar=("COMPILED", "NUMPY", "CONTROL"),
        help="repeats of each implementation (default 30 5 3)",
    )
    ap.add_argument(
        "--cold",
        action="store_true",
        help="compile into a fresh temporary cache, so the set-up time is a compile",
    )
    args = ap.parse_args(argv)
    if min(args.repeats) < 1:
        ap.error("--repeats must be >= 1")
    if args.cold:
        with tempfile.TemporaryDirectory() as tmp:
            os.environ["LCT_OPT_CACHE"] = tmp
            res = run(tuple(args.repeats))
        res["cold_cache"] = True
    else:
        res = run(tuple(args.repeats))
        res["cold_cache"] = False
    print(json.dumps(res, indent=2) if args.json else report(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
