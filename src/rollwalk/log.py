"""Per-tick logging into preallocated arrays, saved as one ``log.npz``.

Channels are declared once with their shape; each tick writes one row. Nothing is
allocated per tick, so a 60 s run at 1 kHz with full logging stays a few tens of MB.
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
        for name, shape in channels.items():
            shape = (shape,) if isinstance(shape, int) else tuple(shape)
            self._data[name] = np.full((self.capacity, *shape), np.nan, dtype=dtype)
        self.meta: dict[str, Any] = {}

    def row(self) -> int:
        """Start a new row and return its index (raises when full)."""
        if self.size >= self.capacity:
            raise IndexError("TickLog is full")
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
        log = cls(size, {k: v.shape[1:] for k, v in channels.items()})
        for k, v in channels.items():
            log._data[k] = v
        log.size = size
        log.meta = {k[5:]: v.item() if v.ndim == 0 else v for k, v in arrays.items() if k.startswith("meta_")}
        return log
