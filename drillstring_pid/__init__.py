"""Top-drive controllers: the paper's PID, stiff PI, SoftSpeed, Z-Torque, and their registry (pure, on the core).

Importing ``drillstring_sim`` first gives its one-BLAS-thread default before numpy loads.
"""

import drillstring_sim  # noqa: F401
