"""Shared fixtures. Tests mirror the package tree: tests/tacsim/... for tacsim/..., and so on."""

import os

# Keep runs reproducible and quiet on small CI machines.
os.environ.setdefault("OMP_NUM_THREADS", "1")
