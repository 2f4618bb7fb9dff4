"""Cell-wise state of a checkpoint: J = det F from the accumulated displacement on the moved mesh,
signed cell volumes, pressures. usage: python3 mesh_quality.py CHECKPOINT_DIR"""
import sys
from pathlib import Path
import numpy as np
from mpi4py import MPI
import ufl, basix.ufl
from dolfinx import fem as dfem
from poroframe import fem

path = Path(sys.argv[1]) / "state.bp"
mesh, ct, ft = fem.read_checkpoint_mesh(path, MPI.COMM_WORLD)
gd = mesh.geometry.dim
V = dfem.functionspace(mesh, basix.ufl.element("Lagrange", mesh.basix_cell(), 2, shape=(gd,)))
Q = dfem.functionspace(mesh, ("Lagrange", 1))
u = dfem.Function(V); pl = dfem.Function(Q); pb = dfem.Function(Q)
fem.read_checkpoint_function(path, u, "u"); fem.read_checkpoint_function(path, pl, "p_l"); fem.read_checkpoint_function(path, pb, "p_b")
D = dfem.functionspace(mesh, ("DG", 0))
x = ufl.SpatialCoordinate(mesh)
def cellwise(expr):
    f = dfem.Function(D)
    f.interpolate(dfem.Expression(expr, D.element.interpolation_points()))
    return f.x.array
Jinv = cellwise(ufl.det(ufl.Identity(gd) - ufl.grad(u)))   # det(F^-1) on the current configuration
J = 1.0 / Jinv
# signed volumes from the geometry
g = mesh.geometry.x[:, :gd]; dm = mesh.geometry.dofmap
a, b, c, d = (g[dm[:, i]] for i in range(4))
sv = np.einsum("ij,ij->i", np.cross(b - a, c - a), d - a) / 6.0
mid = (a + b + c + d) / 4
tag = np.zeros(len(dm), int); tag[ct.indices] = ct.values
print(f"cells {len(dm)}; J min {J.min():.4g} max {J.max():.4g}; det(F^-1) min {Jinv.min():.4g}; cells J<0.3: {(J<0.3).sum()}, J<=0: {(Jinv<=0).sum()}")
print(f"signed volume: {np.sum(sv>0)} positive, {np.sum(sv<0)} negative; |vol| min {np.abs(sv).min():.3e}, median {np.median(np.abs(sv)):.3e}")
for k in np.argsort(J)[:8]:
    print(f"  cell {k} tag {tag[k]} J {J[k]:.4f} at x = {mid[k]*1e3} mm")
print(f"p_l [{pl.x.array.min():.4g}, {pl.x.array.max():.4g}] Pa; p_b [{pb.x.array.min():.4g}, {pb.x.array.max():.4g}] Pa")
gap = pl.x.array - pb.x.array
print(f"gap p_l-p_b max {gap.max():.4g} Pa; u max |u| {np.abs(u.x.array).max()*1e3:.4g} mm")
X = Q.tabulate_dof_coordinates()
order = np.argsort(pb.x.array)[:10]
for i in order:
    print(f"  p_b {pb.x.array[i]:.4g} Pa, p_l {pl.x.array[i]:.4g} at x = {X[i]*1e3} mm")
print("nodes with p_b < -1e4:", int((pb.x.array < -1e4).sum()), "of", len(pb.x.array), "; p_b < 0:", int((pb.x.array < 0).sum()))
