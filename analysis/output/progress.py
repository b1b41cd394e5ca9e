"""The one progress bar (tqdm) on stderr: a command shows it only where
stderr is a terminal, or when asked (``--progress``)."""

from __future__ import annotations

import os
import sys

__all__ = ["progress_bar"]

# The size of a terminal that reports none (a pseudo-terminal nobody sized):
# tqdm would draw no bar on zero lines of zero columns.
FALLBACK_SIZE = (80, 24)


def progress_bar(**options):
    """A ``tqdm`` bar on stderr with ``options`` (``total``, ``desc``,
    ``unit``, ...), as wide as the terminal, :data:`FALLBACK_SIZE` where it
    has no size."""
    from tqdm import tqdm

    try:
        size = os.get_terminal_size(sys.stderr.fileno())
    except (OSError, ValueError):  # not a terminal, or no file descriptor
        size = (0, 0)
    sized = ({"dynamic_ncols": True} if min(size) > 0 else
             dict(zip(("ncols", "nrows"), FALLBACK_SIZE)))
    return tqdm(file=sys.stderr, **sized, **options)
