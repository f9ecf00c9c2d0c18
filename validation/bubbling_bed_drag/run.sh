#!/bin/bash
# Modelling-choice sensitivity of the small default bubbling bed (3000 nylon beads, U = 2.2 m/s),
# 3 s each (run on 2026-12-14): six drag laws, then friction 0.1 and stiffness 8000 N/m with the Huilin-Gidaspow blend.
cd /work/main
# first: the small sediment channel's l = 2 and partial-coupling runs from rest, 6 s (stable step)
[ -f runs/small5/l2_rest/summary.json ] || python validation/sediment_channel/small/run_small_channel.py runs/small5/l2_rest 6.0 2 sediment.particles_start=rest > runs/small5/l2_rest.log 2>&1
[ -f runs/small5/partial_rest/summary.json ] || python validation/sediment_channel/small/run_small_channel.py runs/small5/partial_rest 6.0 1 sediment.particles_start=rest coupling.mode=partial > runs/small5/partial_rest.log 2>&1
run() { out=runs/dragstudy/$1; shift; [ -f $out/summary.json ] && return
  grainflow run validation/bubbling_bed_drag/base.toml --output $out --set output.plot=false "$@" > $out.log 2>&1; }
for law in gidaspow-blend beetstra di-felice wen-yu syamlal-obrien gidaspow; do run $law --set coupling.drag_law=$law; done
run friction0.1 --set contact.friction_coefficient=0.1
run stiffness8000 --set contact.normal_stiffness=8000 --set time.dt=6.666666666666667e-6 --set coupling.substeps=30
