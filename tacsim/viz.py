"""Pictures people look at: a tactile frame as a contact sheet."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def contact_sheet(frame, title: str = "", arrow_gain: float = 5.0, mm_per_px: float | None = None):
    """Sensor image | markers with displacement arrows | indentation heat map, side by side.

    With `mm_per_px`, the markers panel also draws the gel's shear (frame.shear_mm, at the same
    arrow gain) from the contact's centre and names the force and shear the mechanics report."""
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6), constrained_layout=True)
    axes[0].imshow(frame.image)
    axes[0].set_title("tactile image")
    h, w = frame.indentation_mm.shape
    axes[1].imshow(np.full((h, w), 0.92), cmap="gray", vmin=0, vmax=1)
    ini, cur = frame.markers_initial, frame.markers_current
    if len(ini):
        d = cur - ini
        axes[1].scatter(ini[:, 0], ini[:, 1], s=6, c="k")
        axes[1].quiver(ini[:, 0], ini[:, 1], d[:, 0] * arrow_gain, d[:, 1] * arrow_gain, angles="xy",
                       scale_units="xy", scale=1, color="tab:red", width=0.004)
    if mm_per_px is not None and frame.in_contact:
        ys, xs = np.nonzero(frame.contact_mask)
        sx, sy = (np.asarray(frame.shear_mm) / mm_per_px * arrow_gain).tolist()
        if abs(sx) + abs(sy) > 0:
            axes[1].quiver([xs.mean()], [ys.mean()], [sx], [sy], angles="xy", scale_units="xy", scale=1,
                           color="tab:blue", width=0.012)
        fx, fy = frame.shear_force_n
        axes[1].text(0.02, 0.02, f"normal {frame.normal_force_n:.2f} N\nshear ({frame.shear_mm[0]:.3f}, "
                     f"{frame.shear_mm[1]:.3f}) mm = ({fx:.2f}, {fy:.2f}) N (blue)\n"
                     f"twist {np.degrees(frame.twist_rad):.2f} deg", transform=axes[1].transAxes, fontsize=8,
                     va="bottom", bbox=dict(facecolor="white", alpha=0.8, lw=0))
    axes[1].set_xlim(0, w)
    axes[1].set_ylim(h, 0)
    axes[1].set_title(f"markers (arrows x{arrow_gain:g}), max {np.abs(cur - ini).max() if len(ini) else 0:.1f} px")
    im = axes[2].imshow(frame.indentation_mm, cmap="inferno")
    axes[2].set_title(f"indentation (mm), max {frame.indentation_mm.max():.2f}")
    fig.colorbar(im, ax=axes[2], shrink=0.85)
    for ax in axes:
        ax.set_xticks([])
        ax.set_yticks([])
    if title:
        fig.suptitle(title)
    return fig
