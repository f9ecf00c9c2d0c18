#!/bin/bash
# Small-channel Shields sweep (grains started at rest, 4 s) at the stable DEM step dt = 8e-6 s (since 4a8b858): the ten cases'
# u_tau at l = 1; fluid dt 1.6e-4 s (20 sub-steps), 8e-5 s (10) for cases 6-10. Two workers
# share the list: CASES="1 2 3" bash sweep.sh & CASES="10 9 8" bash sweep.sh & (a case whose
# folder exists is skipped). OUT (default runs/sweep3) names the folder of the runs; the
# reduced series of a finished sweep and the figures from them: rederive.sh.
cd "$(dirname "$0")/../../../.."  # the repository root
OUT=${OUT:-runs/sweep3}
mkdir -p $OUT
export NUMBA_NUM_THREADS=1
declare -A UT=([1]=0.013 [2]=0.0222 [3]=0.03 [4]=0.0392 [5]=0.0483 [6]=0.0618 [7]=0.0753 [8]=0.0835 [9]=0.0944 [10]=0.113)
for c in ${CASES:-8 9 1 5 10 3 7 2 4 6}; do
  out=$OUT/case$c  # cases 8 and 9 were first run on 2026-12-19
  if [ -e $out ]; then continue; fi  # done or being run by another worker
  if [ $c -ge 6 ]; then sub=10; else sub=20; fi
  python validation/sediment_channel/small/run_small_channel.py $out 4.0 1 sediment.particles_start=rest sediment.friction_velocity=${UT[$c]} time.dt=8e-6 coupling.substeps=$sub > $out.log 2>&1 && touch $out/done
done
