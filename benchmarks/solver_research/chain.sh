#!/bin/bash
# the final measurement chain (serial, one process at a time)
cd "$(dirname "$0")/../.."      # a checkout of aef69dc with these scripts copied in (see README.md)
S=benchmarks/solver_research
CF=selfp_lower_scaled,a11J_lower_scaled,fs_lower,mult_2,mult_3
for s in 0.6 0.45; do
  timeout 1200 bin/fenicsx python3 $S/linsolve.py --scale $s --t-load 28 --dt-load 7 --transform 1 --direct 1 --configs $CF > $S/out_sweep3_s$s.txt 2>&1
done
timeout 900 bin/fenicsx mpirun -n 2 python3 $S/linsolve.py --scale 0.45 --t-load 28 --dt-load 7 --transform 1 --direct 1 --configs mult_2,mult_3 > $S/out_sweep3_s0.45_np2.txt 2>&1
timeout 1500 bin/fenicsx python3 $S/linsolve.py --scale 0.3 --t-load 28 --dt-load 7 --transform 1 --load-nk 1 --direct 0 --configs mult_2,selfp_lower_scaled > $S/out_sweep3_s0.3.txt 2>&1
timeout 1500 bin/fenicsx python3 $S/newton.py --mesh refined --steps "7x4,1x4" --reuse step > $S/out_newton_refined.txt 2>&1
