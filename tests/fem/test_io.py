"""Checkpoint files: every function comes back under its own name, on any number of ranks."""

from __future__ import annotations

import numpy as np
from mpi4py import MPI

from poroframe import fem
from poroframe.fem.io import stored_name


def test_stored_names_are_one_to_one_and_free_of_the_time_suffix():
    names = ["hypoxia_time", "u@older", "a-b", "a_b", "p_l", "x_time_time", "eps"]
    stored = [stored_name(n) for n in names]
    assert len(set(stored)) == len(names)
    assert not any("_time" in s for s in stored)


def test_a_function_named_like_a_time_stamp_round_trips(tmp_path):
    from dolfinx import mesh as dmesh

    domain = dmesh.create_unit_square(MPI.COMM_WORLD, 3, 3)
    tdim = domain.topology.dim
    domain.topology.create_connectivity(tdim - 1, tdim)
    cells = dmesh.meshtags(domain, tdim, np.arange(domain.topology.index_map(tdim).size_local, dtype=np.int32),
                           np.ones(domain.topology.index_map(tdim).size_local, dtype=np.int32))
    facets = dmesh.locate_entities_boundary(domain, tdim - 1, lambda x: np.isclose(x[0], 0.0))
    facet_tags = dmesh.meshtags(domain, tdim - 1, facets, np.full(len(facets), 2, dtype=np.int32))
    V = fem.dg_space(domain, 0)
    written = {}
    for k, name in enumerate(["hypoxia_time", "eps", "u@older"]):
        f = fem.function(V, name.split("_")[0])
        f.x.array[:] = np.arange(len(f.x.array)) + 10.0 * k
        written[name] = f
    path = tmp_path / "state.bp"
    fem.write_checkpoint(path, domain, cells, facet_tags, written)
    mesh, _, _ = fem.read_checkpoint_mesh(path, MPI.COMM_WORLD)
    W = fem.dg_space(mesh, 0)
    for k, name in enumerate(written):
        g = fem.function(W)
        fem.read_checkpoint_function(path, g, name)
        assert np.allclose(np.sort(g.x.array), np.sort(np.arange(len(g.x.array)) + 10.0 * k))
