#!/bin/bash
# after chain.sh: the monophasic phalanx (u, p_l only), where the fixed-stress term matters
while pgrep -f "benchmarks/solver_research/chain.sh" > /dev/null; do sleep 5; done
cd "$(dirname "$0")/../.."      # a checkout of aef69dc with these scripts copied in (see README.md)
S=benchmarks/solver_research
timeout 900 bin/fenicsx python3 $S/linsolve.py --mono 1 --scale 0.6 --t-load 28 --dt-load 7 --direct 1 --configs preset_scaled,selfp_lower_scaled,a11J_lower_scaled,fs_lower,mult_2 > $S/out_mono_s0.6.txt 2>&1
timeout 900 bin/fenicsx python3 $S/linsolve.py --mono 1 --scale 0.45 --t-load 28 --dt-load 7 --direct 1 --configs selfp_lower_scaled,a11J_lower_scaled,fs_lower > $S/out_mono_s0.45.txt 2>&1
