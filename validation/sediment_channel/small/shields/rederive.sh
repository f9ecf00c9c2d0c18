#!/bin/bash
# The Shields sweep re-derived from the repository. With a finished sweep's run folder
# (sweep.sh, OUT=runs/sweep4): reduce each case into rederive/caseN (its config.toml,
# versions.json and timeseries.csv.gz: time, u_b, q*, C_f, fluid CFL, largest fluid speed at
# every output sample). Without it: only the analysis, from the committed reduced runs:
# rederive/metrics.json, q_star_shields.png, friction_coefficient.png and q_star_time.png
# (window 1.5-4 s; no snapshots are kept, so no profiles), with the first sweep's
# metrics.json (2026-12-19, series not kept) drawn beside.
cd "$(dirname "$0")/../../../.."  # the repository root
HERE=validation/sediment_channel/small/shields
RUNS=${RUNS:-runs/sweep4}
CASES="1 2 3 4 5 6 7 8 9 10"
if [ -d "$RUNS" ]; then
  for c in $CASES; do
    [ -e $RUNS/case$c/done ] || { echo "$RUNS/case$c is not finished"; exit 1; }
    mkdir -p $HERE/rederive/case$c
    cp $RUNS/case$c/config.toml $RUNS/case$c/versions.json $HERE/rederive/case$c/
    python validation/sediment_channel/medium/les_rerun/reduce_series.py \
      timeseries=$RUNS/case$c --into $HERE/rederive/case$c || exit 1
  done
fi
runs=(); opts=()
for c in $CASES; do runs+=($HERE/rederive/case$c); opts+=(--window 1.5,4.0 --label rerun); done
python -m grainflow.validation.sediment_channel "${runs[@]}" "${opts[@]}" --output $HERE/rederive \
  --compare "first sweep (2026-12-19)=$HERE/metrics.json" \
  --note "Shields sweep of the scaled-down CI channel (sweep.sh), rerun: ten cases' u_tau, grains from rest, 4 s each, window 1.5-4 s, from the reduced runs in this folder"
