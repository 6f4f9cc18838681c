"""Test-wide settings: single-threaded BLAS, as the bench runs (``bench/__init__.py``).

The libraries' small matrix products run slower with several BLAS threads on two shared cores, and the
estimator tests several times slower under load; set before numpy is first imported.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
