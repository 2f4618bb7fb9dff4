# The conda-forge route to poroframe's stack (route 1 of bin/fenicsx: an environment that already has
# DOLFINx 0.9 is used as it is):
#   conda env create -f environment.yml && conda activate poroframe
#   pip install --no-deps --no-build-isolation -e . -e plugins/poroframe-builtins -e plugins/poroframe-ldf \
#       -e plugins/poroframe-neohookean
#   make test            # bin/fenicsx finds DOLFINx 0.9 on the host and uses it
# Versions as in the Debian 13 root that bin/fenicsx builds otherwise (DOLFINx 0.9.0, PETSc 3.22).
name: poroframe
channels:
  - conda-forge
dependencies:
  - python=3.12
  - fenics-dolfinx=0.9
  - petsc=3.22
  - petsc4py=3.22
  - mpi4py
  - openmpi
  - adios4dolfinx=0.9
  - python-gmsh
  - pluggy
  - numpy
  - scipy
  - matplotlib
  - pandas
  - salib=1.6
  - pytest
  - pytest-timeout
  - pytest-xdist
  - pip
  - setuptools
