"""Command-line entry points: the composition root of the package (imports lazily).

Before torch or numpy start their thread pools, the commands ask OpenMP to let idle threads
sleep instead of spinning (``OMP_WAIT_POLICY=PASSIVE``, unless the environment says otherwise):
on a CPU shared with other work (planning, data loading, other processes), spinning threads made
a SegNet forward 9–23× slower in our measurements (docs/benchmarks.md, "Perception").
"""

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
