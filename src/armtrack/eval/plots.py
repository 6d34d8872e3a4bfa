"""PNG plots of an evaluation (matplotlib, Agg backend, imported only when plotting)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from armtrack.eval.metrics import Aligned, EvalOptions, Evaluation, frame_errors
from armtrack.io.setup import Setup


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_plots(
    aligned: Aligned,
    ev: Evaluation,
    setup: Setup,
    out_dir: str | Path,
    *,
    options: EvalOptions | None = None,
) -> list[Path]:
    """Write ``error.png``, ``xyz.png`` and, when the truth has marks, ``repeatability.png``.

    Returns
    -------
    list of Path
        The files written.
    """
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    err = frame_errors(aligned, setup, options=options)
    t = aligned.time_s
    written = []

    fig, (ax3d, axlos) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    ax3d.plot(t, 100 * err.hand_m, label="hand tip", lw=1)
    ax3d.plot(t, 100 * err.elbow_m, label="elbow", lw=1)
    ax3d.axhline(100 * ev.loss_threshold_m, color="r", ls="--", lw=1, label="loss threshold")
    unknown = ~np.all(np.isfinite(aligned.track_hand_world), axis=1)
    if np.any(unknown):
        ax3d.plot(t[unknown], np.zeros(np.count_nonzero(unknown)), "kx", ms=3, label="no track value")
    ax3d.set_ylabel("3D error (cm)")
    ax3d.legend(loc="upper left", fontsize="small")
    ax3d.grid(alpha=0.3)
    axlos.plot(t, err.los_pct, lw=1, color="C2")
    axlos.axhline(0.0, color="k", lw=0.5)
    axlos.set_ylabel(f"line-of-sight error\n(% of {ev.camera_to_shoulder_m:.2f} m)")
    axlos.set_xlabel("time (s)")
    axlos.grid(alpha=0.3)
    fig.suptitle(
        f"hand RMS {100 * ev.hand_rms_m:.2f} cm, line of sight max {ev.los_max_pct:.1f} %, "
        f"tracked {100 * ev.tracked_share:.1f} %"
    )
    fig.tight_layout()
    written.append(out / "error.png")
    fig.savefig(written[-1], dpi=100)
    plt.close(fig)

    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    std = aligned.track_hand_std_world
    for k, (ax, name) in enumerate(zip(axes, "xyz", strict=True)):
        truth, track = aligned.truth_hand_world[:, k], aligned.track_hand_world[:, k]
        ax.plot(t, truth, "k", lw=1, label="truth")
        ax.plot(t, track, "C0", lw=1, label="track")
        if std is not None and np.any(np.isfinite(std[:, k])):
            band = 2.0 * std[:, k]
            ax.fill_between(
                t, track - band, track + band, color="C0", alpha=0.2, lw=0, label="track ± 2 reported std"
            )
            # the axis spans the positions, not a band that may reach far beyond them
            both = np.concatenate([truth, track])
            both = both[np.isfinite(both)]
            if len(both):
                margin = 0.1 * float(np.ptp(both)) + 0.05
                ax.set_ylim(float(np.min(both)) - margin, float(np.max(both)) + margin)
        ax.set_ylabel(f"hand {name} (m)")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    written.append(out / "xyz.png")
    fig.savefig(written[-1], dpi=100)
    plt.close(fig)

    if ev.marks:
        shoulder = setup.arm.shoulder_world
        fig, (axy, axz) = plt.subplots(1, 2, figsize=(10, 5))
        for i, m in enumerate(ev.marks):
            pts = 100 * (m.points_world - shoulder)
            truth = 100 * (m.truth_points_world.mean(axis=0) - shoulder)
            colour = f"C{i % 10}"
            label = f"mark {m.mark} (std {100 * m.std_3d_m:.2f} cm)"
            axy.plot(pts[:, 0], pts[:, 1], "o", color=colour, ms=4, label=label)
            axz.plot(pts[:, 0], pts[:, 2], "o", color=colour, ms=4)
            axy.plot(truth[0], truth[1], "+", color=colour, ms=12, mew=2)
            axz.plot(truth[0], truth[2], "+", color=colour, ms=12, mew=2)
        for ax, ylab in ((axy, "Y (cm)"), (axz, "Z (cm)")):
            ax.set_xlabel("X (cm)")
            ax.set_ylabel(ylab)
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(alpha=0.3)
        axy.legend(fontsize="small")
        fig.suptitle("hand tip per round at each mark, relative to the shoulder (+ truth)")
        fig.tight_layout()
        written.append(out / "repeatability.png")
        fig.savefig(written[-1], dpi=100)
        plt.close(fig)
    return written
