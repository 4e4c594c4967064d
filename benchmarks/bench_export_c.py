"""Execution time, stack and state size of the generated DOB-CPC step, beside Python.

Exports the controller (default gains or a JSON gain set) at a rate, builds a timing harness
with gcc -O2 that calls ``lct_dobcpc_step`` on recorded inputs, and reports the median ns
per step over repeats; the stack of each function from gcc's ``-fstack-usage``; and the
state struct size. The baseline is the same controller step evaluated from Python through
CasADi (one call per step).

    python benchmarks/bench_export_c.py [--gains results/gains/v15-a6.json] [--rate 1000]
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from lct_opt import load_gains, load_model, load_scenario, setup_controller
from lct_opt.studies.export_c import PREFIX, controller_function, export_c
from lct_opt.tuning.gainfile import load_gainset

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "lct_dobcpc.h"

int main(int argc, char **argv) {
  FILE *in = fopen(argv[1], "r");
  long reps = atol(argv[2]);
  char line[512];
  double (*rows)[4] = malloc(sizeof(double[4]) * 200000);
  long n = 0;
  while (n < 200000 && fgets(line, sizeof line, in))
    if (sscanf(line, "%lf,%lf,%lf,%lf", &rows[n][0], &rows[n][1], &rows[n][2], &rows[n][3]) == 4)
      n++;
  fclose(in);
  lct_dobcpc_state s;
  volatile double sink = 0.0;
  for (long r = 0; r < reps; r++) {
    struct timespec t0, t1;
    lct_dobcpc_init(&s);
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (long k = 0; k < n; k++)
      sink += lct_dobcpc_step(&s, rows[k][0], rows[k][1], rows[k][2], rows[k][3]);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    printf("%.3f\n", ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / n);
  }
  printf("state_bytes %zu\n", sizeof(lct_dobcpc_state));
  free(rows);
  return sink == 12345.678;
}
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gains", default=None, help="JSON gain set (default: default gains)")
    ap.add_argument("--controller", default="hinf+lqrdob")
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if shutil.which("gcc") is None:
        print("no gcc on this machine: nothing to time")
        return 0
    model = load_model()
    if args.gains:
        gs = load_gainset(args.gains, model)
        setup = setup_controller(gs.controller, gs.gains, gs.hinf)
        sc = load_scenario(gs.doc["scenarios"][0])
    else:
        setup = setup_controller(args.controller, load_gains())
        sc = load_scenario("v15-a6")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        res = export_c(setup, model, sc, args.rate, out, record_seconds=20.0)
        (out / "bench.c").write_text(HARNESS)
        srcs = [f"{PREFIX}.c", f"{PREFIX}_core.c", "bench.c"]
        subprocess.run(
            ["gcc", "-std=c99", "-O2", "-fstack-usage", *srcs, "-o", "bench", "-lm"],
            cwd=out,
            check=True,
            capture_output=True,
        )
        run = subprocess.run(
            ["./bench", "inputs.csv", str(args.repeats)],
            cwd=out,
            check=True,
            capture_output=True,
            text=True,
        ).stdout.split("\n")
        ns = [float(x) for x in run[: args.repeats]]
        state_bytes = int(run[args.repeats].split()[1])
        stack = {}
        for su in out.glob("*.su"):
            for line in su.read_text().splitlines():
                fn, size = line.split("\t")[0].split(":")[-1], int(line.split("\t")[1])
                stack[fn] = size
        step_stack = (
            stack.get(f"{PREFIX}_step", 0)
            + stack.get(f"{PREFIX}_core", 0)
            + max((v for k, v in stack.items() if k.startswith("casadi_f")), default=0)
        )
        # Python baseline: the same step through CasADi, one call per step.
        dt_c = sc.dt * round(1 / (res.rate_hz * sc.dt))
        f = controller_function(setup, setup.inputs(model, sc), dt_c, name="lct_bench_py")
        rows = np.loadtxt(out / "inputs.csv", delimiter=",", skiprows=1)[:2000]
        s = np.zeros(f.size1_in(0))
        t0 = time.perf_counter()
        for a, w, m, r in rows:
            u, s = f(s, [a, w, m], r)
        py_ns = (time.perf_counter() - t0) / len(rows) * 1e9
    med = statistics.median(ns)
    outd = {
        "controller": setup.name,
        "rate_hz": args.rate,
        "steps_per_repeat": 20000,
        "c_ns_per_step_median": med,
        "c_ns_per_step_min": min(ns),
        "python_casadi_ns_per_step": py_ns,
        "speedup": py_ns / med,
        "state_bytes": state_bytes,
        "stack_bytes_step": step_stack,
        "stack_by_function": stack,
        "budget_fraction_at_rate": med * 1e-9 * args.rate,
    }
    if args.json:
        print(json.dumps(outd, indent=2))
        return 0
    print(f"{setup.name} at {args.rate:g} Hz; {args.repeats} repeats of 20000 recorded steps")
    print(f"  generated C step   {med:9.1f} ns median (min {min(ns):.1f})")
    print(f"  Python via CasADi  {py_ns:9.1f} ns per step   ratio {py_ns / med:.0f}x")
    parts = {
        k: v
        for k, v in stack.items()
        if k in (f"{PREFIX}_step", f"{PREFIX}_core") or k.startswith("casadi_f")
    }
    print(
        f"  state struct {state_bytes} bytes; stack of one step {step_stack} bytes "
        f"(gcc -fstack-usage: {parts})"
    )
    print(f"  uses {100 * med * 1e-9 * args.rate:.4f} % of the {1e3 / args.rate:g} ms period")
    return 0


if __name__ == "__main__":
    sys.exit(main())
