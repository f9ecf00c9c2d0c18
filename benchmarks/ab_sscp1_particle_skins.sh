#!/bin/bash
# A/B of 2026-12-21 (per-particle skins, df44938) on the developed SSCP-I bed (runs/sscp1_dev,
# t = 0.65 s of a 2.19 m/s run): the engine before the change (a57731e = b5ba80b plus
# `bench --repeat`, a git worktree at /tmp/wt_base) with the case's former 1.5 mm skin against this code with the case's
# per-particle skins, alternating. Usage: benchmarks/ab_sscp1_particle_skins.sh ROUNDS
rounds=${1:-3}
for r in $(seq $rounds); do
  echo "start $(GRAINFLOW_CACHE_DIR=/tmp/gfc_base PYTHONPATH=/tmp/wt_base/src NUMBA_NUM_THREADS=2 \
    python -m grainflow.cli bench sscp1 --from-run runs/sscp1_dev --steps 40 --repeat 3 \
    --set neighbors.skin=1.5e-3 2>&1 | grep -A3 'wall time' | grep -v fluid: | tr '\n' ' ')"
  echo "new   $(NUMBA_NUM_THREADS=2 python -m grainflow.cli bench sscp1 --from-run runs/sscp1_dev \
    --steps 40 --repeat 3 --set neighbors.skin=2.0e-3 --set neighbors.skin_min=1.0e-3 \
    --set neighbors.skin_lookahead=1.0e-3 2>&1 | grep -A3 'wall time' | grep -v fluid: | tr '\n' ' ')"
done
