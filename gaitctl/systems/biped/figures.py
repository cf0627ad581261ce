"""Figures 2-5 of the biped paper, drawn headless from a `BipedReport`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .tiles import TilePolicy

MOVING_AVERAGE = 50


def _figure(width: float = 6.4, height: float = 4.0):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), layout="constrained")
    return figure, figure.subplots()


def learning_curve(report, path: Path) -> Path:
    """Fig. 2: the average cost per step so far, and its moving average, per run."""
    figure, axes = _figure()
    for run in report.learning:
        steps = np.arange(1, len(run.costs) + 1)
        axes.plot(steps, np.cumsum(run.costs) / steps, linewidth=1, alpha=0.8, label=f"seed {run.seed}")
        if len(run.costs) >= MOVING_AVERAGE:
            window = np.convolve(run.costs, np.ones(MOVING_AVERAGE) / MOVING_AVERAGE, mode="valid")
            axes.plot(steps[MOVING_AVERAGE - 1:], window, linewidth=0.6, alpha=0.35, color="grey")
    axes.set_xlabel("step")
    axes.set_ylabel("average cost per step, g = |x - x_d|^2 / 2")
    axes.set_title(f"learning curves (grey: {MOVING_AVERAGE}-step moving average)")
    axes.legend(fontsize=6, ncol=2)
    figure.savefig(path)
    return path


def trajectory(report, path: Path) -> Path:
    """Fig. 3: theta_roll from standing still on both feet, under the first run's learned
    policy, w = 0 and the hand-designed law (each marked where it fell, if it did)."""
    shown = [report.standing[0]] + [w for w in report.standing if not w.controller.startswith("learned")]
    figure = _figure(6.4, 2.2 * len(shown))[0]
    figure.clear()
    for axes, walk in zip(figure.subplots(len(shown), 1, sharex=True, squeeze=False)[:, 0], shown):
        t, roll = zip(*walk.trajectory)
        axes.plot(t, roll, linewidth=1)
        axes.set_ylabel("theta_roll (rad)")
        first = f"walks from step {walk.first_walking}" if walk.first_walking else "does not walk"
        fell = f", fell at {walk.fell_at:.1f} s" if walk.fell_at is not None else ""
        axes.set_title(f"{walk.controller}: {first}{fell}", fontsize=9)
    axes.set_xlabel("time (s)")
    figure.suptitle("roll from standing still on both feet, flat ground", fontsize=10)
    figure.savefig(path)
    return path


def policy_map(policy: TilePolicy, path: Path) -> Path:
    """Fig. 4: the learned command u over the tiles of (theta_roll, d theta_roll/dt)."""
    figure, axes = _figure(5.6, 4.0)
    grid = np.array(policy.weights).reshape(policy.roll.tiles, policy.velocity.tiles)
    reach = float(np.max(np.abs(grid))) or 1.0  # centred on 0, so a tile never learned reads as no command
    image = axes.imshow(grid.T, origin="lower", aspect="auto", cmap="coolwarm", vmin=-reach, vmax=reach,
                        extent=[policy.roll.low, policy.roll.high, policy.velocity.low, policy.velocity.high])
    figure.colorbar(image, label="u, right ankle roll (rad)")
    axes.set_xlabel("theta_roll (rad)")
    axes.set_ylabel("d theta_roll / dt (rad/s)")
    axes.set_title("learned policy")
    figure.savefig(path)
    return path


def return_maps(before: np.ndarray, after: np.ndarray, path: Path) -> Path:
    """Fig. 5: x(n) against x(n+1) before (w = 0) and after learning, with the line of slope one."""
    figure = _figure(9.0, 4.0)[0]
    figure.clear()
    for axes, crossings, title in zip(figure.subplots(1, 2), (before, after), ("before learning (w = 0)",
                                                                             "after learning")):
        now, later = crossings[:, :-1].ravel(), crossings[:, 1:].ravel()
        keep = ~(np.isnan(now) | np.isnan(later))
        axes.plot(now[keep], later[keep], ".", markersize=3, color="tab:blue")
        axes.plot([0, 1.6], [0, 1.6], color="tab:red", linewidth=1)
        axes.set_xlim(0, 1.6)
        axes.set_ylim(0, 1.6)
        axes.set_xlabel("d theta_roll/dt at crossing n (rad/s)")
        axes.set_ylabel("d theta_roll/dt at crossing n + 1 (rad/s)")
        axes.set_title(title)
    figure.savefig(path)
    return path


def draw(report, out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    return [learning_curve(report, out / "biped_fig2_learning_curve.png"),
            trajectory(report, out / "biped_fig3_roll_from_standstill.png"),
            policy_map(report.policy, out / "biped_fig4_policy.png"),
            return_maps(report.before, report.eigenvalues[2].fits[0].crossings, out / "biped_fig5_return_maps.png")]
