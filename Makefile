# poroframe — everything runs through bin/fenicsx (FEniCSx 0.9, built once if the host lacks it).
FENICSX  ?= bin/fenicsx
SCENARIO ?= $(firstword $(wildcard scenarios/oxygen_phalanx.toml) $(wildcard scenarios/column_biphasic.toml))
OUT      ?=
PYTEST_ARGS ?=

.PHONY: env run test test-mpi bench compare docs clean
env:            ## build (once) and check the FEniCSx 0.9 environment
	$(FENICSX) poroframe --version

run:            ## the main job (SCENARIO=...)
	$(FENICSX) poroframe run $(SCENARIO) --overwrite $(if $(OUT),--out $(OUT))

# make test's pytest-xdist workers (TEST_JOBS=1: one process, no xdist). The 2-rank tests run one
# at a time on one worker (tests/conftest.py), the others share both.
TEST_JOBS ?= 2
XDIST     = $(if $(filter-out 0 1,$(TEST_JOBS)),-n $(TEST_JOBS) --dist loadgroup)

test:           ## unit, verification and 2-rank MPI tests
	$(FENICSX) python3 -m pytest -q -p no:cacheprovider --durations=15 $(XDIST) $(PYTEST_ARGS)

bench:          ## benchmarks (long): CSV + PNG under benchmarks/results/
	$(FENICSX) python3 -m pytest -q -p no:cacheprovider -m benchmark -o addopts="" benchmarks $(PYTEST_ARGS)

VARIANT  ?=
compare:        ## the three phalanx sets (full protocol, 2 ranks) against the in-vivo LDF corridor; VARIANT=_quick or _draft
	for s in 1 2 3; do $(FENICSX) mpirun -n 2 poroframe run scenarios/phalanx_set$$s$(VARIANT).toml --quiet --overwrite --out results/phalanx_set$$s$(VARIANT) || exit 1; done
	$(FENICSX) poroframe experiment --out results/experiment$(VARIANT) \
	  --simulations results/phalanx_set1$(VARIANT) results/phalanx_set2$(VARIANT) results/phalanx_set3$(VARIANT)

docs:           ## the documentation site (Sphinx + MyST) in docs/_build/html, warnings are errors
	$(FENICSX) python3 -m sphinx -q -W --keep-going -b html docs docs/_build/html
	@echo "docs: docs/_build/html/index.html"

clean:
	rm -rf .fenicsx results docs/_build docs/_generated
