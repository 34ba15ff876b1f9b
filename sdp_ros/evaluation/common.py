"""Helpers shared by the ``sdp-evaluate`` sub-commands (:mod:`sdp_ros.evaluation.saliency`,
:mod:`sdp_ros.evaluation.discovery`, :mod:`sdp_ros.evaluation.sdp`): headless plotting, output
files, progress lines. No rclpy import.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys
from typing import Any


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the non-interactive Agg backend (imported on first use)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def save_figure(fig: Any, path: str | Path, title: str | None = None,
                dpi: float | None = None) -> Path:
    """Give ``fig`` the suptitle ``title`` (if any), lay it out, write it to ``path`` and close.

    The parent directory is created. ``dpi`` None keeps the figure's own. Returns ``path``.
    """
    plt = pyplot()
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if dpi is None:
        fig.savefig(path)
    else:
        fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def output_dir(args: argparse.Namespace) -> Path | None:
    """``--out`` of ``args`` as a created directory, or None when it was not given."""
    out = getattr(args, 'out', None)
    if out is None:
        return None
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return out


def write_json(path: str | Path, obj: Any) -> Path:
    """Write ``obj`` as compact JSON to ``path``; returns ``path``."""
    path = Path(path)
    path.write_text(json.dumps(obj))
    return path


def progress(tag: str, message: str) -> None:
    """One ``[tag] message`` progress line on stderr (stdout is kept for ``--json``)."""
    print(f'[{tag}] {message}', file=sys.stderr, flush=True)
