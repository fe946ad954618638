"""The plots a researcher expects after a run, drawn from the log only."""

from __future__ import annotations

import gc
from pathlib import Path

import numpy as np

from rollwalk.constants import SIDES
from rollwalk.log import TickLog
from rollwalk.metrics import commanded_yaw_rate, heading_frame_velocity, yaw_rate


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: points drawn per time-series line at most: a figure is ~900 px wide at the plots' 110 dpi
MAX_LINE_POINTS = 4000


def envelope(
    t: np.ndarray, y: np.ndarray, max_points: int = MAX_LINE_POINTS
) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` thinned for drawing: unchanged up to ``max_points`` samples; beyond, the samples
    are cut into consecutive buckets and each keeps its minimum and its maximum, in time order
    (so a one-tick spike is still drawn). A line of a 60 s run at 1 kHz is 60 000 points, which
    matplotlib copies several times per line (its data, the (N, 2) path, the transformed path)."""
    n = y.shape[0]
    if n <= max_points:
        return t, y
    size = -(-n // (max_points // 2))  # ceil: samples per bucket
    buckets = -(-n // size)
    padded = np.concatenate([y, np.full(buckets * size - n, y[-1])]).reshape(buckets, size)
    base = np.arange(buckets) * size
    pair = np.stack([base + np.argmin(padded, axis=1), base + np.argmax(padded, axis=1)], axis=1)
    index = np.minimum(np.sort(pair, axis=1).ravel(), n - 1)
    return t[index], y[index]


def _line(ax, t: np.ndarray, y: np.ndarray, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN202
    """``ax.plot(t, y, …)`` of a time series, drawn through :func:`envelope`."""
    return ax.plot(*envelope(t, y), *args, **kwargs)


def _shade_single_support(ax, t: np.ndarray, phase: np.ndarray) -> None:
    """Shade LS (blue) and RS (orange) intervals, like Fig. 3."""
    phase = phase.ravel().astype(int)
    colours = {1: ("tab:blue", "LS"), 2: ("tab:orange", "RS")}
    edges = np.flatnonzero(np.diff(phase) != 0) + 1
    starts = np.concatenate([[0], edges])
    ends = np.concatenate([edges, [phase.size - 1]])
    for s, e in zip(starts, ends, strict=True):
        if phase[s] in colours:
            ax.axvspan(t[s], t[e], color=colours[phase[s]][0], alpha=0.12, lw=0)


def push_intervals(t: np.ndarray, force: np.ndarray) -> list[tuple[float, float]]:
    """(start, end) [s] of the ticks on which an external push force was applied."""
    pushed = np.linalg.norm(force, axis=1) > 0
    if not pushed.any():
        return []
    edges = np.flatnonzero(np.diff(pushed.astype(int)) != 0) + 1
    starts = np.concatenate([[0], edges])
    ends = np.concatenate([edges, [pushed.size]])
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    return [(float(t[s]), float(t[e - 1]) + dt) for s, e in zip(starts, ends, strict=True) if pushed[s]]


def _mark_pushes(ax, pushes: list[tuple[float, float]], label: bool) -> None:
    """Pushes (rollwalk.sim.disturbances): a red band over each push's duration."""
    for i, (start, end) in enumerate(pushes):
        ax.axvspan(start, end, color="tab:red", alpha=0.25, lw=0, label="push" if label and i == 0 else None)


def plot_all(log: TickLog, out_dir: str | Path, title: str = "") -> list[Path]:
    """Write every plot of the run into ``out_dir``; returns the paths."""
    plt = _pyplot()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t = log["time"].ravel()
    phase = log["phase"].ravel()
    paths: list[Path] = []

    def save(fig, name: str) -> None:
        fig.tight_layout()
        path = out_dir / f"{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        # a closed figure is a reference cycle (figure ↔ axes ↔ artists, each line a copy of its
        # data): freed by the next full collection, not at close. Collecting here keeps one
        # figure alive at a time: the plots of a 60 s rolling run peaked 42 MB lower
        gc.collect()
        paths.append(path)

    pushes = push_intervals(t, log["external_force"]) if "external_force" in log.names else []
    # Fig. 7: CoM velocity against the reference, in the heading frame (the command's frame)
    velocity = {
        name: heading_frame_velocity(log, name)
        for name in ("com_velocity_true", "com_velocity_est", "com_velocity_ref")
    }
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for ax, k, label in ((axes[0], 0, "forward"), (axes[1], 1, "lateral")):
        _line(ax, t, velocity["com_velocity_true"][:, k], label="CoM velocity (true)", color="tab:blue")
        _line(
            ax,
            t,
            velocity["com_velocity_est"][:, k],
            label="CoM velocity (estimated)",
            color="tab:cyan",
            lw=0.8,
        )
        _line(ax, t, velocity["com_velocity_ref"][:, k], label="planner reference", color="tab:red", lw=0.8)
        _line(ax, t, log["command"][:, k], "--", color="tab:green", label="command")
        _shade_single_support(ax, t, phase)
        _mark_pushes(ax, pushes, label=k == 0)
        ax.set_ylabel(f"CoM velocity {label} [m/s]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="lower right", fontsize=8)
    axes[0].set_title(title or "CoM velocity")
    axes[1].set_xlabel("time [s]")
    save(fig, "com_velocity")

    if np.any(commanded_yaw_rate(log) != 0.0):  # steering: the yaw rate and the path from above
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        _line(axes[0], t, yaw_rate(log), label="yaw rate (true)", color="tab:blue")
        _line(axes[0], t, commanded_yaw_rate(log), "--", color="tab:green", label="command")
        axes[0].set_xlabel("time [s]")
        axes[0].set_ylabel("yaw rate [rad/s]")
        axes[0].legend(loc="lower left", fontsize=8)
        axes[0].grid(alpha=0.3)
        com = log["com_position_true"]
        axes[1].plot(com[:, 0], com[:, 1], color="tab:blue", label="CoM (true)")
        every = max(1, t.size // 25)
        yaw = log["base_rpy_true"][::every, 2]
        axes[1].quiver(
            com[::every, 0], com[::every, 1], np.cos(yaw), np.sin(yaw), color="tab:gray", width=0.003
        )
        axes[1].set_aspect("equal", adjustable="datalim")
        axes[1].set_xlabel("x [m]")
        axes[1].set_ylabel("y [m]")
        axes[1].set_title("path from above (arrows: heading)")
        axes[1].grid(alpha=0.3)
        save(fig, "steering")

    # Base orientation.
    fig, ax = plt.subplots(figsize=(8, 3.5))
    rpy = log["base_rpy_true"]
    for k, name in enumerate(("roll", "pitch", "yaw")):
        _line(ax, t, rpy[:, k], label=name)
    _shade_single_support(ax, t, phase)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("base orientation [rad]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    save(fig, "base_orientation")

    # Cart-LIPM: wheel (ZMP) against CoM in x, relative to the CoM.
    fig, ax = plt.subplots(figsize=(8, 3.5))
    com_x = log["com_position_true"][:, 0]
    wheels = log["wheel_centre_true"]
    _line(
        ax,
        t,
        log["zmp_ref"][:, 0] - log["com_position_ref"][:, 0],
        color="tab:red",
        lw=0.8,
        label="planned x_p − x_c (Cart-LIPM)",
    )
    _line(ax, t, wheels[:, 0, 0] - com_x, label="left wheel x − CoM x")
    _line(ax, t, wheels[:, 1, 0] - com_x, label="right wheel x − CoM x")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("offset [m]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    save(fig, "wheel_vs_com")

    # Torques against limits, normalised.
    fig, ax = plt.subplots(figsize=(8, 4))
    ratio = log["tau"] / np.asarray(log.meta["effort_limit"])
    names = list(log.meta.get("joint_names", [f"joint {k}" for k in range(ratio.shape[1])]))
    for k in range(ratio.shape[1]):
        _line(ax, t, ratio[:, k], lw=0.7, label=str(names[k]))
    ax.axhline(1.0, color="k", ls="--", lw=0.8)
    ax.axhline(-1.0, color="k", ls="--", lw=0.8)
    ax.set_ylim(-1.1, 1.1)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("τ / τ_max")
    ax.legend(fontsize=6, ncol=4)
    ax.grid(alpha=0.3)
    save(fig, "torques")

    # Contact forces.
    fig, ax = plt.subplots(figsize=(8, 3.5))
    forces = log["contact_force"]
    for w, side in enumerate(SIDES):
        _line(ax, t, forces[:, w, 2], label=f"{side} f_z")
        _line(ax, t, forces[:, w, 0], lw=0.7, label=f"{side} f_x")
        _line(ax, t, forces[:, w, 1], lw=0.7, label=f"{side} f_y")
    _shade_single_support(ax, t, phase)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("WBC contact force [N]")
    ax.legend(fontsize=7, ncol=3)
    ax.grid(alpha=0.3)
    save(fig, "contact_forces")

    # Footholds / wheel paths (top view) and wheel heights.
    fig, axes = plt.subplots(2, 1, figsize=(8, 6))
    for w, side in enumerate(SIDES):
        axes[0].plot(wheels[:, w, 0], wheels[:, w, 1], label=f"{side} wheel centre")
        _line(axes[1], t, wheels[:, w, 2], label=f"{side} wheel centre z")
        _line(axes[1], t, log["wheel_centre_ref"][:, w, 2], "--", lw=0.7, label=f"{side} reference z")
    axes[0].plot(log["com_position_true"][:, 0], log["com_position_true"][:, 1], "k", lw=0.8, label="CoM")
    if "foothold_y_ref" in log and np.any(np.isfinite(log["foothold_y_ref"])):
        # the footstep MPC's first planned foothold y_p,1 (eq. 12), drawn at the CoM's x
        planned = log["foothold_y_ref"].ravel()
        ok = np.isfinite(planned)
        axes[0].scatter(
            log["com_position_true"][ok, 0][::20],
            planned[ok][::20],
            s=4,
            c="tab:red",
            label="planned foothold y_p,1",
        )
    axes[0].set_xlabel("x [m]")
    axes[0].set_ylabel("y [m]")
    axes[0].legend(fontsize=7)
    axes[0].grid(alpha=0.3)
    _shade_single_support(axes[1], t, phase)
    axes[1].set_xlabel("time [s]")
    axes[1].set_ylabel("height [m]")
    axes[1].legend(fontsize=7, ncol=2)
    axes[1].grid(alpha=0.3)
    save(fig, "footholds")
    return paths
