"""Space–time convergence of the phalanx (issue 18): a mesh ladder × Δt × time scheme for the three
parameter sets over the full protocol, against a converged reference; resumable across sessions.

    bin/fenicsx python3 -m benchmarks.space_time plan   [SELECTION]      # the runs, their state, estimates
    bin/fenicsx python3 -m benchmarks.space_time run    [SELECTION] [--budget-minutes M] [--partial]
    bin/fenicsx python3 -m benchmarks.space_time report [--results DIR] [--out DIR]

The modules, each importing only those above it:

- ``runs``: the plan (pure): a run's name, its scenario overrides, the default ladder and the
  reference's checks.
- ``metrics``: errors between probe series, observed orders, Richardson projections (numpy only).
- ``store``: the files: a run's work directory, its segments, its committed probes and statistics.
- ``cost``: wall-time estimates and the budget's decisions.
- ``execute``: running the ``poroframe run`` subprocesses, stopping and resuming them.
- ``analysis``: the report's numbers from the committed results: errors against the references,
  the time-corrected references, the study's mesh-convergence table, the cheapest configuration.
- ``convergence``: the report's lines on the reference's own error (its space and time parts).
- ``report``: the report itself (markdown, CSV, Pareto plots).
- ``cli``: the command line (``python3 -m benchmarks.space_time``).
"""

# the modules in the order above: each imports only those before it (tests/benchmark_space_time/test_package.py)
MODULES = ("runs", "metrics", "store", "cost", "execute", "analysis", "convergence", "report", "cli")
