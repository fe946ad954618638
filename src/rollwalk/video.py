"""Video (MP4 through imageio-ffmpeg, which ships its own ffmpeg binary) and snapshot strips."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rollwalk.errors import DependencyError


class VideoWriter:
    """Collects RGB frames at ``fps`` and writes an H.264 MP4 when closed."""

    def __init__(self, path: str | Path, fps: int = 30):
        try:
            import imageio.v2 as imageio
        except ImportError as exc:  # pragma: no cover
            raise DependencyError(
                "video needs imageio and imageio-ffmpeg: pip install imageio imageio-ffmpeg"
            ) from exc
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fps = fps
        self._writer = imageio.get_writer(self.path, fps=fps, codec="libx264", quality=7, macro_block_size=8)
        self.frames_written = 0

    def add(self, frame: np.ndarray) -> None:
        self._writer.append_data(np.asarray(frame, dtype=np.uint8))
        self.frames_written += 1

    def close(self) -> None:
        self._writer.close()


def snapshot_strip(frames: list[np.ndarray], path: str | Path, labels: list[str] | None = None) -> Path:
    """Side-by-side snapshots (like the paper's Fig. 6, 8–10) saved as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    n = max(1, len(frames))
    fig, axes = plt.subplots(1, n, figsize=(3.2 * n, 2.8))
    axes = np.atleast_1d(axes)
    for k, ax in enumerate(axes):
        if k < len(frames):
            ax.imshow(frames[k])
            if labels:
                ax.set_title(labels[k], fontsize=9)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
