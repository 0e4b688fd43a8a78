"""Test configuration: one torch thread per test process (pytest-xdist runs one process per core)."""

import os

import torch as th

os.environ.setdefault("MPLBACKEND", "Agg")
th.set_num_threads(1)
