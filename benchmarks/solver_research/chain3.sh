#!/bin/bash
# after chain2.sh: the refined mesh, linear tests (serial) and Newton–Krylov on 2 ranks
while pgrep -f "benchmarks/solver_research/chain2.sh" > /dev/null; do sleep 5; done
cd "$(dirname "$0")/../.."      # a checkout of aef69dc with these scripts copied in (see README.md)
S=benchmarks/solver_research
timeout 720 bin/fenicsx python3 $S/linsolve.py --mesh refined --t-load 28 --dt-load 7 --transform 1 --load-nk 1 --direct 0 --configs mult_2 > $S/out_sweep3_refined.txt 2>&1
timeout 900 bin/fenicsx mpirun -n 2 python3 $S/newton.py --mesh refined --steps "7x4,1x3" --reuse step > $S/out_newton_refined_np2.txt 2>&1
