"""Hazard responses in progress, for the work in the process that gives way to them.

A response (from detection to a verified, refused or failed upload) is the service's one
deadline.  The API's requests run in the same process, under the same GIL as the link threads
that carry the upload, and 32 clients kept it busy enough to slow a response by 40 %
(``bench/bench_api.py --response``): work that can wait checks :attr:`active` and waits.
"""

from __future__ import annotations

import threading

__all__ = ["ResponsesInProgress"]


class ResponsesInProgress:
    """A count of the hazard responses under way, across vehicles and threads."""

    def __init__(self) -> None:
        self._count = 0
        self._lock = threading.Lock()

    @property
    def active(self) -> bool:
        return self._count > 0

    def begin(self) -> None:
        with self._lock:
            self._count += 1

    def end(self) -> None:
        with self._lock:
            if self._count <= 0:
                raise RuntimeError("a response ended that never began")
            self._count -= 1
