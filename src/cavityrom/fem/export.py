"""Mode shapes to VTK (``modes.vtu``) through meshio, and P2 node data for plotting.

The r-z section is written as quadratic triangles (``triangle6``) in the plane (x, y) = (z, r);
each mode is a point-data vector (U_z, U_r, U_θ), so ParaView's "Warp By Vector" on the first
two components shows the deformed section and the third is the out-of-plane (circumferential)
amplitude. Point data names are ``<bc>/n<harmonic>/<index> <frequency> Hz <family>``.
"""

from __future__ import annotations

from pathlib import Path

import meshio
import numpy as np
import skfem

from .._io import atomic_path
from .result import ModalResult

__all__ = ["P2Nodes", "write_vtu"]


class P2Nodes:
    """The P2 nodes of the basis: coordinates, triangle6 connectivity and dof maps.

    Attributes
    ----------
    points : (N, 2) array
        [r, z] of each P2 node (vertices and mid-side nodes), metres.
    triangles : (M, 6) array
        triangle6 connectivity (VTK/meshio order: 3 vertices, then edges 01, 12, 20).
    dofs : (3, N) array
        dof index of U_r, U_z, U_θ at each node.
    """

    def __init__(self, basis: skfem.Basis):
        dofs = np.array(basis.split_indices())           # (3, N): component dofs, node order
        scalar = basis.split_bases()[0]
        self.points = scalar.doflocs.T.copy()
        self.triangles = scalar.element_dofs.T.copy()     # P2: 3 vertex dofs, then 3 edges
        self.dofs = dofs

    def field(self, shape: np.ndarray) -> np.ndarray:
        """(N, 3) nodal (U_r, U_z, U_θ) of one dof vector."""
        return np.asarray(shape)[self.dofs].T


def write_vtu(path: str | Path, result: ModalResult, basis: skfem.Basis) -> Path:
    """Write every stored mode shape of ``result`` as point data of one ``.vtu`` file.

    Parameters
    ----------
    path : path
        Output file (written atomically).
    result : ModalResult
    basis : skfem.Basis
        The ``ElementVector(ElementTriP2(), 3)`` basis of the mesh (the same dof layout for
        every harmonic, see :func:`cavityrom.fem.system.harmonic_basis`).
    """
    nodes = P2Nodes(basis)
    points = np.column_stack([nodes.points[:, 1], nodes.points[:, 0], np.zeros(len(nodes.points))])
    data = {}
    for mode in result.modes:
        if mode.key not in result.shapes:
            continue
        U = nodes.field(result.shape(mode))
        name = (f"{mode.bc}/n{mode.harmonic}/{mode.index:02d} {mode.frequency_hz:.3f} Hz "
                f"{mode.family}")
        data[name] = np.column_stack([U[:, 1], U[:, 0], U[:, 2]])
    mesh = meshio.Mesh(points, [("triangle6", nodes.triangles)], point_data=data)
    path = Path(path)
    with atomic_path(path) as tmp:
        meshio.write(tmp, mesh, file_format="vtu", compression=None)
    return path
