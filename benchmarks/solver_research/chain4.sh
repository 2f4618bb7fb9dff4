#!/bin/bash
while pgrep -f "benchmarks/solver_research/chain3.sh" > /dev/null; do sleep 5; done
cd /work/baseline
timeout 300 bin/fenicsx python3 benchmarks/solver_research/pivots.py > benchmarks/solver_research/out_pivots.txt 2>&1
