#!/bin/bash
# A/B of 2026-12-21 (work-balanced chunks 427fe17, packed pair rows 31f3216) on an SSCP-I bed
# state (RUN, default runs/sscp1_dev2: the 2.19 m/s run at t = 5.8 s): the engine before
# those changes (a326121, a git worktree at /tmp/wt_base) against this code, the same case
# settings (per-particle skins), alternating.
# Usage: benchmarks/ab_sscp1_chunks_packed_rows.sh ROUNDS [RUN]
rounds=${1:-3}
run=${2:-runs/sscp1_dev2}
opts="--from-run $run --steps 40 --repeat 3 --set neighbors.skin=2.0e-3 \
  --set neighbors.skin_min=1.0e-3 --set neighbors.skin_lookahead=1.0e-3"
for r in $(seq $rounds); do
  echo "start $(GRAINFLOW_CACHE_DIR=/tmp/gfc_base PYTHONPATH=/tmp/wt_base/src NUMBA_NUM_THREADS=2 \
    python -m grainflow.cli bench sscp1 $opts 2>&1 | grep -A3 'wall time' | grep -v fluid: | tr '\n' ' ')"
  echo "new   $(NUMBA_NUM_THREADS=2 python -m grainflow.cli bench sscp1 $opts 2>&1 \
    | grep -A3 'wall time' | grep -v fluid: | tr '\n' ' ')"
done
