"""A packed state: one float64 buffer with named, shaped slices.

The engine (`AdaptiveSubsystem`) keeps its whole state - theta, P, the filter
histories, the target-filter numerators, the regressor's arrays, the counters -
in one buffer. `PackedLayout` records where each named piece lives
(name -> (offset, shape)); the objects' attributes are views into the buffer,
so the compiled step, save/restore and the python-control I/O system all see
one state, and copying the state is one buffer copy.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["PackedLayout"]


class PackedLayout:
    """Named slices of a 1-D float64 buffer, in the order they were added.

    Examples
    --------
    >>> lay = PackedLayout()
    >>> lay.add("theta", (3,)); lay.add("P", (3, 3))
    0
    3
    >>> lay.size
    12
    >>> buf = np.zeros(lay.size)
    >>> lay.views(buf)["P"].shape
    (3, 3)
    """

    def __init__(self):
        self._slots: dict[str, tuple[int, tuple[int, ...]]] = {}
        self.size = 0

    def add(self, name: str, shape) -> int:
        """Append a slice of the given shape; return its offset."""
        if name in self._slots:
            raise ValueError(f"PackedLayout: `name` must be new; got {name!r} twice.")
        shape = tuple(int(s) for s in shape)
        offset = self.size
        self._slots[name] = (offset, shape)
        self.size += math.prod(shape)
        return offset

    def __contains__(self, name) -> bool:
        return name in self._slots

    def __iter__(self):
        return iter(self._slots)

    def offset(self, name: str) -> int:
        return self._slots[name][0]

    def shape(self, name: str) -> tuple:
        return self._slots[name][1]

    def as_dict(self) -> dict:
        """{name: (offset, shape)}, in buffer order."""
        return dict(self._slots)

    def view(self, buf: np.ndarray, name: str) -> np.ndarray:
        """The slice `name` of `buf` as a view of its shape (C-contiguous)."""
        offset, shape = self._slots[name]
        return buf[offset:offset + math.prod(shape)].reshape(shape)

    def views(self, buf: np.ndarray) -> dict:
        """{name: view} for every slice."""
        return {name: self.view(buf, name) for name in self._slots}
