"""grainflow: CFD-DEM for dense particle-laden flows.

Soft- and hard-sphere DEM, point forces with history models, a volume-averaged
incompressible flow solver with LES, and their coupling (see the README).

The hot loops are Numba kernels with their own threads; BLAS is used only for small dot
products, where multi-threaded OpenBLAS busy-waits against the Numba threads on a loaded
machine (measured: np.vdot of 24,000 numbers 17 ms instead of 0.008 ms). BLAS is therefore
limited to one thread unless the user set the variables before importing grainflow.
"""

import os as _os

for _name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_name, "1")

__version__ = "0.1.0"
