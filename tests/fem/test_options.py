"""Raw PETSc options checked before a run (poroframe.fem.options): unknown names, unknown type
names and unreadable values are named; options PETSc reads only at set-up pass."""

import pytest

from poroframe.fem import options, solvers

SOLVER = {"preset": "lagged", "line_search": "basic", "max_iterations": 10, "linear_rtol": 1e-8,
          "linear_solver": "mumps"}


def problems(raw, preset="lagged"):
    return dict(options.problems(solvers.petsc_options(dict(SOLVER, preset=preset)), raw))


@pytest.mark.parametrize("preset", solvers.PRESETS)
def test_good_options_pass(preset):
    raw = {"ksp_max_it": 200, "snes_linesearch_damping": 0.8, "fieldsplit_u_ksp_type": "cg",
           "mat_mumps_icntl_14": 100, "ksp_monitor": ""}
    if preset in ("direct", "chord"):
        raw.pop("ksp_max_it")           # preonly reads no Krylov options
    assert problems(raw, preset) == {}
    assert problems({}, preset) == {}


def test_unknown_name():
    assert "did you mean 'ksp_rtol'" in problems({"ksp_rtlo": 1e-3})["ksp_rtlo"]


def test_unknown_type_names_list_the_registered_ones():
    why = problems({"ksp_type": "no_such_krylov", "pc_type": "nope"})
    assert "unknown type name" in why["ksp_type"] and "gmres" in why["ksp_type"]
    assert "unknown type name" in why["pc_type"] and "jacobi" in why["pc_type"]


def test_text_for_a_number():
    assert "'abc' refused" in problems({"ksp_rtol": "abc"})["ksp_rtol"]


def test_a_check_leaves_the_options_database_as_it_was():
    from petsc4py import PETSc

    before = dict(PETSc.Options().getAll())
    problems({"ksp_type": "nope", "ksp_rtlo": 1})
    assert dict(PETSc.Options().getAll()) == before
