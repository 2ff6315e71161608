"""What every picture shares: matplotlib on the Agg backend (no display needed) and saving
a figure: parent folders created, the figure closed, the path returned."""

from __future__ import annotations

from pathlib import Path


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: str | Path, bbox_tight: bool = False) -> Path:
    """Save ``fig`` to ``path`` (parent folders created) and close it. Laid out with
    ``tight_layout``, or, with ``bbox_tight``, cropped to its drawn area."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if bbox_tight:
        fig.savefig(path, bbox_inches="tight")
    else:
        fig.tight_layout()
        fig.savefig(path)
    pyplot().close(fig)
    return path
