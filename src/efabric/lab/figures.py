"""Writing matplotlib figures: headless backend, atomic replace (nothing half-written on failure)."""

from __future__ import annotations

from pathlib import Path

from efabric.files import atomic_path


def save_figure(fig, path: str, dpi: int = 120) -> None:
    """Save `fig` to `path` through a temporary file in the same folder (umask modes), then close it."""
    import matplotlib.pyplot as plt

    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi, format=Path(path).suffix[1:].lower() or "png")
    finally:
        plt.close(fig)


def plot_tensile(result, path: str) -> None:
    """Stress-strain plot of a TensileResult (loading and unloading), written atomically to `path`."""
    from efabric.lab.rig import figure_axes

    fig, ax = figure_axes((5, 3.5))
    ax.plot(100 * result.strain, result.stress, "o-", ms=3, label="loading")
    if len(result.unload_strain):
        ax.plot(100 * result.unload_strain, result.unload_stress, "--", label="unloading")
    ax.set_xlabel("strain (%)")
    ax.set_ylabel("stress (N/m)")
    ax.set_title(f"tensile, {result.angle_deg:g} deg from warp")
    ax.legend()
    save_figure(fig, path)
