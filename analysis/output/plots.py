"""Figures: the one lazy import of matplotlib's pyplot (on the Agg backend,
no display needed) and the whole-or-absent figure writer."""

from __future__ import annotations

from pathlib import Path

from .files import atomic_path

__all__ = ["pyplot", "save_figure"]


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend, imported on first use."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path, **kwargs) -> Path:
    """``fig.savefig`` to ``path`` (its format from the suffix), whole or absent."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=Path(path).suffix.lstrip("."), **kwargs)
    return Path(path)
