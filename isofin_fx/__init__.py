"""isofin-fx: geometrically exact isogeometric beam networks on dolfinx/PETSc."""
