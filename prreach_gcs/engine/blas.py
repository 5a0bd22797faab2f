"""One BLAS thread for the engine's small dense algebra.

The engine's matrices are tiny (12 x 12 closed loops, 48 unknowns, a few dozen constraints):
OpenBLAS's worker threads cost more than they give, and on a shared, loaded machine far more
(measured on the 2-core CI box: one SLSQP iteration on 48 unknowns took 57 ms with OpenBLAS's
default threads and 0.9 ms with one).  Solves and assessments run inside
:func:`single_threaded_blas`; parallelism comes from processes, not BLAS threads.
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from functools import cache

from threadpoolctl import ThreadpoolController

__all__ = ["single_threaded_blas"]


@cache
def _controller() -> ThreadpoolController:
    """The process's thread pools, found once (finding them reads the loaded libraries)."""
    return ThreadpoolController()


def single_threaded_blas() -> AbstractContextManager[object]:
    """Limit BLAS to one thread within the block."""
    return _controller().limit(limits=1, user_api="blas")
