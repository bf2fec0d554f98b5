"""Line plots of the experiments and the report (matplotlib, headless: the Agg backend)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class Line:
    """One line of a panel: x and y (None: a gap), matplotlib's format string and label."""

    x: Sequence[float | None]
    y: Sequence[float | None]
    style: str = "-"
    label: str | None = None


@dataclass(frozen=True)
class Panel:
    """One set of axes: its lines and labels."""

    lines: Sequence[Line]
    ylabel: str
    title: str | None = None


def _float(v: float | None) -> float:
    return float("nan") if v is None else float(v)


def save_panels(
    path: Path,
    panels: Sequence[Panel],
    *,
    xlabel: str,
    title: str | None = None,
    size: tuple[float, float] = (7.0, 4.0),
) -> Path:
    """``panels`` stacked (sharing x) in one PNG at ``path``; returns ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(panels), 1, figsize=size, sharex=True, squeeze=False)
    ax: Any
    for ax, p in zip(axes[:, 0], panels, strict=True):
        for line in p.lines:
            ax.plot([_float(v) for v in line.x], [_float(v) for v in line.y], line.style,
                    label=line.label)  # fmt: skip
        ax.set_ylabel(p.ylabel)
        if p.title:
            ax.set_title(p.title)
        ax.grid(alpha=0.3)
        if any(line.label for line in p.lines):
            ax.legend(fontsize="small")
    axes[-1, 0].set_xlabel(xlabel)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
