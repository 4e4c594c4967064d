#!/usr/bin/env bash
# Regenerate everything under results/ (and the calibration overlay) from the shipped
# inputs, in dependency order. About 7 minutes on a free 2-core machine.
set -euo pipefail
cd "$(dirname "$0")/.."
lct-opt model --json > results/model.json
lct-opt synth --method riccati --plot-weights results/hinf_weights.png --json > results/synth_riccati_summary.json
lct-opt synth --method lmi --json > results/synth_lmi_summary.json || true  # LMI controller: see README
[ "${SKIP_CALIBRATE:-0}" = 1 ] || lct-opt calibrate --tune
lct-opt tune --all
lct-opt tune --all --spec tuning/dob_cpc_p.toml --out results/gains_p
lct-opt tune --robust
lct-opt compare --seeds 8 --out results/compare
lct-opt compare --seeds 8 --tuned results/gains results/gains_p --out results/compare_tuned
lct-opt sweep sweeps/default.toml --out results/sweeps/default
lct-opt analyze report --out results/analysis --executor local --gains results/gains/v15-a6.json --gains results/gains/v20-a10.json --gains results/gains/robust.json
lct-opt embedded --gains results/gains/v15-a6.json results/gains/v20-a10.json results/gains/robust.json --out results/embedded
lct-opt export-c --gains results/gains/v15-a6.json --rate 1000 --out results/embedded/c_v15-a6 --json > results/embedded/export_c_v15-a6.json
