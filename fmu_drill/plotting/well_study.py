"""Figures of the deviated-well studies (studies/well_study.py)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_regime_map(rmap: dict, path, title: str = "") -> None:
    """SSI (colour, value in each cell) over dynamic friction coefficient x surface speed,
    the cells where the bit sticks outlined."""
    mu = np.asarray(rmap["mu_dynamic"], dtype=float)
    rpm = np.asarray(rmap["rpm"], dtype=float)
    ssi = np.asarray(rmap["ssi"], dtype=float)
    stick = np.asarray(rmap["stick_fraction"], dtype=float)
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    im = ax.imshow(ssi, origin="lower", aspect="auto", cmap="viridis",
                   extent=(-0.5, rpm.size - 0.5, -0.5, mu.size - 0.5))
    for i in range(mu.size):
        for j in range(rpm.size):
            ax.text(j, i, f"{ssi[i, j]:.2f}" + ("\nstick" if stick[i, j] > 0 else ""),
                    ha="center", va="center", fontsize=8,
                    color="w" if ssi[i, j] < 0.6 * np.nanmax(ssi) else "k")
            if stick[i, j] > 0:
                ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, ec="r",
                                           lw=1.5))
    ax.set_xticks(range(rpm.size), [f"{x:g}" for x in rpm])
    ax.set_yticks(range(mu.size), [f"{x:g}" for x in mu])
    ax.set_xlabel("surface speed set-point [rpm]")
    ax.set_ylabel("wall friction, dynamic (static = 1.5 x)")
    fig.colorbar(im, ax=ax, label="stick-slip severity SSI")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


__all__ = ["plot_regime_map"]
