#!/bin/bash
while pgrep -f "benchmarks/solver_research/chain3.sh" > /dev/null; do sleep 5; done
cd "$(dirname "$0")/../.."      # a checkout of aef69dc with these scripts copied in (see README.md)
timeout 300 bin/fenicsx python3 benchmarks/solver_research/pivots.py > benchmarks/solver_research/out_pivots.txt 2>&1
