#!/bin/bash
# A/B of 2026-12-21 (the eigen pressure solver, skipped contact tests, spill buffers, half lists):
# alternate the code before those changes (350330f, checked out with
# `git worktree add /tmp/wt0 350330f`) and the working tree on the developed SSCP-I bed
# (runs/sscp1_dev: t = 0.65 s of a 2.19 m/s run)
cd /work/main
for i in 1 2 3; do
  for v in old new; do
    if [ $v = old ]; then
      out=$(cd /tmp/wt0 && GRAINFLOW_CACHE_DIR=/tmp/wt0cache PYTHONPATH=/tmp/wt0/src python -m grainflow.cli bench sscp1 --from-run /work/main/runs/sscp1_dev --set neighbors.skin=1.0e-3 --steps 50 "$@" 2>&1)
    else
      out=$(grainflow bench sscp1 --from-run runs/sscp1_dev --set neighbors.skin=1.5e-3 --steps 50 "$@" 2>&1)
    fi
    echo "$out" | grep -E "wall time|split|DEM:|fluid:|particle-steps" | tr '\n' ' '; echo " [$v]"
  done
done
