"""The ROS shell: the plant, recorder, player and Rerun-bridge nodes, their runtime and supervision.  Imports no controller.

Importing this package (which every node executable does before its own module runs) sets one BLAS
thread unless the environment says otherwise: the plant's per-period matrix products are small and gain
nothing from threads, while a BLAS thread spinning on a shared core costs the realtime loop milliseconds
of step jitter (the N-element string at 100 Hz: p99 604 ms with the default threads, 0.52 ms with one).
"""

import os as _os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_name, "1")
