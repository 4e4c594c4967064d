#!/usr/bin/env bash
# Regenerate everything under results/ (and the shipped calibration and default H-inf
# controller) from the shipped inputs, in dependency order. About 50 minutes on a free 2-core
# machine (WITH_RECONSTRUCTION=1 adds the drive-reconstruction study). Every output goes
# where --out says; run-dependent facts go to run.json files.
set -euo pipefail
cd "$(dirname "$0")/.."
lct-opt synth --method riccati --out results/hinf_riccati.json --plot-weights results/hinf_weights.png --json > results/synth_riccati_summary.json
cp results/hinf_riccati.json lct_opt/data/controllers/hinf_riccati.json  # the shipped default
lct-opt synth --method lmi --out results/hinf_lmi.json --json > results/synth_lmi_summary.json
lct-opt synth --tables --out results/synth_lmi --json > /dev/null  # the h2hinf row takes many minutes
if [ "${SKIP_CALIBRATE:-0}" != 1 ]; then
  lct-opt calibrate --tune --out results/calibration.toml
  cp results/calibration.toml lct_opt/data/calibration.toml  # the shipped calibration
fi
lct-opt model --json > results/model.json  # after the calibration: it reports the calibrated k_T
lct-opt tune --all --out results/gains
lct-opt tune --all --spec dob_cpc_p --out results/gains_p
lct-opt tune --robust --out results/gains
lct-opt tune --all --spec dob_cpc_constrained --out results/gains_robust  # hard constraints
lct-opt tune --all --spec dob_cpc_constrained --no-constraints --out results/gains_robust_free
lct-opt constraint-cost --constrained results/gains_robust --unconstrained results/gains_robust_free --out results/constraint_cost
lct-opt tune --pareto --spec dob_cpc_constrained --out results/pareto
lct-opt compare --seeds 100-163 --out results/compare
lct-opt compare --seeds 100-163 --tuned results/gains results/gains_p --out results/compare_tuned
lct-opt compare --protocol paper --seeds 100-163 --out results/compare_paper
lct-opt sweep sweeps/default.toml --out results/sweeps/default
lct-opt analyze report --out results/analysis --executor local --gains results/gains/v15-a6.json --gains results/gains/v20-a10.json --gains results/gains/robust.json
lct-opt embedded --gains results/gains/v15-a6.json results/gains/v20-a10.json results/gains/robust.json --out results/embedded
lct-opt embedded --gains results/gains_robust/v15-a6.json results/gains_robust/v20-a10.json --out results/embedded_robust
lct-opt export-c --gains results/gains/v15-a6.json --rate 1000 --out results/embedded/c_v15-a6 --json > results/embedded/export_c_v15-a6.json
if [ "${WITH_RECONSTRUCTION:-0}" = 1 ]; then  # the drive-reconstruction study (about 20 minutes)
  lct-opt reconstruct --seeds 100-131 --out results/reconstruction
fi
lct-opt report --all --out results  # results/index.html, from the saved results above
python scripts/screenshot_report.py results /tmp/lct_index.png --height 6000  # no broken images
