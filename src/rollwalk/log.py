"""Per-tick logging into preallocated arrays, saved as one ``log.npz``.

Channels are declared once with their shape; each tick writes one row. Nothing is
allocated per tick. Every channel is a view of one packed buffer ``(capacity, width)`` (its
columns in declaration order), so that a tick can write its whole row with one call
(:meth:`TickLog.write_row`) instead of one assignment per channel. A 60 s run at 1 kHz of the
shipped robot's 174 columns is 84 MB.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


class TickLog:
    """A table of named channels, one row per control tick."""

    def __init__(self, capacity: int, channels: dict[str, tuple[int, ...] | int], dtype: Any = np.float64):
        self.capacity = int(capacity)
        self.size = 0
        self._data: dict[str, np.ndarray] = {}
        shapes = {name: (s,) if isinstance(s, int) else tuple(s) for name, s in channels.items()}
        widths = {name: int(np.prod(shape, dtype=np.int64)) for name, shape in shapes.items()}
        self.width = sum(widths.values())  # columns of one row
        # (capacity, width): row k holds every channel's values of tick k, in declaration order
        self._buffer: np.ndarray | None = np.full((self.capacity, self.width), np.nan, dtype=dtype)
        start = 0
        for name, shape in shapes.items():
            columns = self._buffer[:, start : start + widths[name]]
            self._data[name] = columns.reshape((self.capacity, *shape), copy=False)  # a view, never a copy
            start += widths[name]
        self.meta: dict[str, Any] = {}

    def row(self) -> int:
        """Start a new row and return its index (raises when full)."""
        if self.size >= self.capacity:
            raise IndexError("TickLog is full")
        self.size += 1
        return self.size - 1

    def write_row(self, parts: list) -> int:
        """Start a new row and write every channel of it at once: ``parts`` are 1-D arrays (or
        sequences of numbers) whose concatenation is the row, channels in declaration order with
        each channel's values flattened (C order); returns the row's index. Raises ValueError
        when their lengths do not add up to :attr:`width` (the row is then not counted), and
        for a loaded log (its channels are separate arrays)."""
        if self._buffer is None:
            raise ValueError("write_row needs a log built with TickLog(capacity, channels)")
        if self.size >= self.capacity:
            raise IndexError("TickLog is full")
        np.concatenate(parts, out=self._buffer[self.size])
        self.size += 1
        return self.size - 1

    def channel(self, name: str) -> np.ndarray:
        """The full preallocated array of ``name`` (write into ``channel(name)[row]``)."""
        return self._data[name]

    def __getitem__(self, name: str) -> np.ndarray:
        """The recorded rows of channel ``name``."""
        return self._data[name][: self.size]

    def __contains__(self, name: str) -> bool:
        return name in self._data

    @property
    def names(self) -> list[str]:
        return list(self._data)

    def as_dict(self) -> dict[str, np.ndarray]:
        return {name: self[name] for name in self._data}

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = {f"meta_{k}": np.asarray(v) for k, v in self.meta.items()}
        np.savez_compressed(path, **self.as_dict(), **meta)
        return path

    @classmethod
    def load(cls, path: str | Path) -> TickLog:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        channels = {k: v for k, v in arrays.items() if not k.startswith("meta_")}
        size = len(next(iter(channels.values()))) if channels else 0
        log = cls(0, {})
        log.capacity = size
        log._buffer = None  # the loaded channels are arrays of their own
        log._data = dict(channels)
        log.width = sum(int(np.prod(v.shape[1:], dtype=np.int64)) for v in channels.values())
        log.size = size
        log.meta = {k[5:]: v.item() if v.ndim == 0 else v for k, v in arrays.items() if k.startswith("meta_")}
        return log
