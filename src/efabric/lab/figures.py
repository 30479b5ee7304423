"""Writing matplotlib figures: headless backend, atomic replace (nothing half-written on failure)."""

from __future__ import annotations

import os
import tempfile


def save_figure(fig, path: str, dpi: int = 120) -> None:
    """Save `fig` to `path` through a temporary file in the same folder, then close it."""
    import matplotlib.pyplot as plt

    fd, tmp = tempfile.mkstemp(suffix=os.path.splitext(path)[1] or ".png",
                               dir=os.path.dirname(os.path.abspath(path)))
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=dpi)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.remove(tmp)
