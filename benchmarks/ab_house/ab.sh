#!/bin/bash
# A/B of the issue-27 restructuring: OLD and NEW are checkouts (git worktree add --detach DIR
# COMMIT) of 44424c0 and 26b7524; each bench runs the package of one checkout through
# PYTHONPATH, the two alternated in one loop (old first in odd rounds, new first in even
# rounds, so a steady drift of the machine falls on both alike). Default Numba threads (2).
#   OLD=/tmp/gf_test_wt NEW=/tmp/gf_new_wt OUT=benchmarks/ab_house bash benchmarks/ab_house/ab.sh dem 5
#   OLD=... NEW=... OUT=... bash benchmarks/ab_house/ab.sh sscp1 5
what=${1:-dem}; rounds=${2:-5}; out=${OUT:-benchmarks/ab_house}; mkdir -p "$out"
out=$(cd "$out" && pwd)
for r in $(seq 1 "$rounds"); do
  if [ $((r % 2)) = 1 ]; then order="old new"; else order="new old"; fi
  for v in $order; do
    if [ $v = old ]; then src=$OLD/src; else src=$NEW/src; fi
    start=$(date +%s)
    if [ "$what" = dem ]; then
      (cd /tmp && PYTHONPATH=$src python -m grainflow.cli bench dem --size 100k \
        --json "$out/dem_${v}_$r.json" > "$out/dem_${v}_$r.txt" 2>&1)
    else
      (cd /tmp && PYTHONPATH=$src python -m grainflow.cli bench sscp1 --steps 50 \
        --json "$out/sscp1_${v}_$r.json" > "$out/sscp1_${v}_$r.txt" 2>&1)
    fi
    echo "$what round $r $v rc=$? wall=$(( $(date +%s) - start ))s load=$(cut -d' ' -f1-3 /proc/loadavg)"
  done
done
