import sys; sys.path.insert(0, __import__("os").path.dirname(__import__("os").path.abspath(__file__)))
from mpi4py import MPI
from poroframe.plugin import load_registry
from poroframe.scenario import load
registry = load_registry()
for s in map(float, sys.argv[1:]):
    ov = [f"geometry.size_probe={0.5e-3*s}", f"geometry.size_inlet={1e-3*s}", f"geometry.size_far={1.5e-3*s}"]
    sc = load("scenarios/phalanx_set1_draft.toml", registry, ov)
    g = registry.geometries["phalanx"].build(MPI.COMM_WORLD, sc.geometry.parameters)
    m = g.mesh
    print(s, m.topology.index_map(3).size_local, m.topology.index_map(0).size_local, flush=True)
