"""feedload: minimum-energy attitude of flexible feed guides and the load on a gun's feed mechanism.

The physics it computes is written down in ``docs/model.md``; the README shows the commands.
"""

import os

# The linear algebra here is on matrices of a few dozen rows, where BLAS threads only
# fight feedload's own worker threads; keep BLAS single-threaded unless the user says.
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

__version__ = "0.1.0"
