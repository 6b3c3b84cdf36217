"""A small bounded, thread-safe memo for worker-side set-up keyed by content digests.

The worker builds a controller program, loads a compiled kernel, verifies a gain file or
plans fixed-point ranges once per distinct content (the keys are SHA-256 digests of what the
value is a pure function of), not once per case. A long-lived worker serving many campaigns
must not grow without bound, so the memo keeps the ``maxsize`` most recently used values.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any, TypeVar

__all__ = ["BoundedMemo"]

V = TypeVar("V")


class BoundedMemo:
    """Least-recently-used memo: :meth:`get` returns the value of ``key``, building it with
    ``build()`` (outside the lock, so a slow build does not block other keys) when absent.
    Two threads building the same key at once keep the first value stored."""

    def __init__(self, maxsize: int) -> None:
        if maxsize < 1:
            raise ValueError(f"maxsize must be >= 1, got {maxsize}")
        self.maxsize = maxsize
        self._lock = threading.Lock()
        self._data: OrderedDict[Hashable, Any] = OrderedDict()

    def get(self, key: Hashable, build: Callable[[], V]) -> V:
        """The memoised value of ``key`` (built and stored when absent)."""
        with self._lock:
            if key in self._data:
                self._data.move_to_end(key)
                return self._data[key]
        value = build()
        with self._lock:
            value = self._data.setdefault(key, value)
            self._data.move_to_end(key)
            while len(self._data) > self.maxsize:
                self._data.popitem(last=False)
        return value

    def __len__(self) -> int:
        with self._lock:
            return len(self._data)

    def __contains__(self, key: Hashable) -> bool:
        with self._lock:
            return key in self._data
