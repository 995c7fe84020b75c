"""Matplotlib figures (Agg backend), each written as PNG (for Markdown) and PDF (for LaTeX).

Every drawing function takes the data and a path stem and writes stem.png and stem.pdf
atomically; figures share one size and style so they read well on GitHub."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from hkbproof.report import write_atomic

plt.rcParams.update({"font.size": 11, "axes.grid": True, "grid.alpha": 0.3, "figure.dpi": 100,
                     "axes.spines.top": False, "axes.spines.right": False})

# tab10 is a ListedColormap, but the stubs type get_cmap as the base Colormap (no .colors)
NODE_COLOURS: tuple[tuple[float, float, float], ...] = plt.get_cmap("tab10").colors  # type: ignore[attr-defined]


def new_figure(width: float = 7.5, height: float = 3.8) -> tuple[plt.Figure, plt.Axes]:
    fig, ax = plt.subplots(figsize=(width, height), layout="constrained")
    return fig, ax


def new_subplots(rows: int, cols: int, width: float, height: float) -> tuple[plt.Figure, np.ndarray]:
    """A grid of axes, flattened (always an array, also for one)."""
    fig, axes = plt.subplots(rows, cols, figsize=(width, height), layout="constrained", squeeze=False)
    return fig, axes.ravel()


def save(fig: plt.Figure, stem: Path) -> None:
    """Write stem.png (150 dpi) and stem.pdf atomically, then close the figure."""
    formats: tuple[tuple[str, dict[str, Any]], ...] = (("png", {"dpi": 150}), ("pdf", {}))
    for ext, kw in formats:
        buf = io.BytesIO()
        fig.savefig(buf, format=ext, **kw)
        write_atomic(stem.with_suffix(f".{ext}"), buf.getvalue())
        # the layout (in figure fractions) is the same for both formats: solved once, for the PNG
        fig.set_layout_engine("none")
    plt.close(fig)


def _finish(fig: plt.Figure, ax: plt.Axes, stem: Path, *, xlabel: str, ylabel: str, title: str = "",
            logy: bool = False, ylim: tuple[float, float] | None = None) -> None:
    """Labels, scale, limits and a legend beside the axes (never over the data), then save."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if logy:
        ax.set_yscale("log")
    if ylim:
        ax.set_ylim(*ylim)
    if title:
        ax.set_title(title)
    ax.legend(fontsize=9, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
    save(fig, stem)


def plot_positions(t: np.ndarray, positions: np.ndarray, stem: Path, *, title: str = "",
                   labels: Sequence[str] | None = None) -> None:
    """x_i1(t) for every node."""
    fig, ax = new_figure()
    n = positions.shape[1]
    for k in range(n):
        ax.plot(t, positions[:, k], lw=1.0, color=NODE_COLOURS[k % 10],
                label=labels[k] if labels else f"node {k + 1}")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("position $x_{i,1}$")
    if title:
        ax.set_title(title)
    if n <= 10:
        ax.legend(fontsize=9, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
    save(fig, stem)


def plot_series(t: np.ndarray, series: dict[str, np.ndarray], stem: Path, *, ylabel: str,
                title: str = "", logy: bool = False, hlines: dict[str, float] | None = None,
                ylim: tuple[float, float] | None = None) -> None:
    """One or more time series (rho_g(t), eta(t), ...) on shared axes, with optional
    labelled horizontal reference lines."""
    fig, ax = new_figure()
    styles = ["-", "--", "-.", ":"]
    for k, (label, y) in enumerate(series.items()):
        ax.plot(t, y, styles[k % 4], lw=1.2, label=label)
    for k, (label, level) in enumerate((hlines or {}).items()):
        ax.axhline(level, color=f"C{len(series) + k}", ls=":", lw=1.5, label=label)
    _finish(fig, ax, stem, xlabel="time t (s)", ylabel=ylabel, title=title, logy=logy, ylim=ylim)


def clipped_bars(means: Sequence[float], stds: Sequence[float], lo: float = 0.0, hi: float = 1.0) -> np.ndarray:
    """yerr (2, n) for mean - std .. mean + std cut at the range [lo, hi] of a metric."""
    m, s = np.asarray(means, dtype=float), np.asarray(stds, dtype=float)
    return np.stack([m - np.maximum(m - s, lo), np.minimum(m + s, hi) - m])


def plot_errorbars(labels: Sequence[str], means: Sequence[float], stds: Sequence[float], stem: Path, *,
                   ylabel: str, reference: dict[str, Sequence[float]] | None = None, title: str = "") -> None:
    """Mean (circle) and standard deviation (bar) per category, as in the paper's Fig. syncLev6a,
    the bar clipped to the metric's range [0, 1] (`clipped_bars`); `reference` adds other values
    per category (e.g. the paper's) as crosses."""
    fig, ax = new_figure(6.0, 3.8)
    x = np.arange(len(labels))
    ax.errorbar(x, means, yerr=clipped_bars(means, stds), fmt="o", capsize=6, ms=7, color="C0",
                label="ours: mean ± std (clipped to [0, 1])")
    for k, (label, vals) in enumerate((reference or {}).items()):
        ax.plot(x, vals, "x", ms=9, mew=2, color=f"C{k + 1}", label=label)
    ax.set_xticks(x, labels)
    ax.set_ylabel(ylabel)
    ax.set_ylim(0, 1.05)
    if title:
        ax.set_title(title)
    ax.legend(fontsize=9, loc="lower right")
    save(fig, stem)


def plot_lines(x: np.ndarray, series: dict[str, np.ndarray], stem: Path, *, xlabel: str, ylabel: str,
               title: str = "", logy: bool = False, bands: dict[str, tuple[np.ndarray, np.ndarray]] | None = None,
               vlines: dict[str, float] | None = None, points: dict[str, tuple[float, float]] | None = None,
               ylim: tuple[float, float] | None = None) -> None:
    """Curves against a swept parameter, with optional shaded bands (e.g. mean ± std),
    labelled vertical lines (thresholds) and single marked points (the paper's values)."""
    fig, ax = new_figure()
    for k, (label, y) in enumerate(series.items()):
        ax.plot(x, y, "-", lw=1.6, color=f"C{k}", label=label)
        if bands and label in bands:
            lo, hi = bands[label]
            ax.fill_between(x, lo, hi, color=f"C{k}", alpha=0.2, lw=0)
    for k, (label, xv) in enumerate((vlines or {}).items()):
        ax.axvline(xv, color="0.3", ls=["--", ":", "-."][k % 3], lw=1.3, label=label)
    for k, (label, (px, py)) in enumerate((points or {}).items()):
        ax.plot(px, py, "X", ms=10, color=f"C{len(series) + k}", label=label)
    _finish(fig, ax, stem, xlabel=xlabel, ylabel=ylabel, title=title, logy=logy, ylim=ylim)


def plot_heatmap(x: np.ndarray, y: np.ndarray, z: np.ndarray, stem: Path, *, xlabel: str, ylabel: str,
                 cbar_label: str, title: str = "", vmin: float = 0.0, vmax: float = 1.0) -> None:
    """z[i, j] over the grid x[j], y[i] (darker = lower, as in the paper's heatmaps)."""
    fig, ax = new_figure(6.4, 4.6)
    mesh = ax.pcolormesh(x, y, z, shading="nearest", cmap="gray", vmin=vmin, vmax=vmax)
    fig.colorbar(mesh, ax=ax, label=cbar_label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(False)
    if title:
        ax.set_title(title)
    save(fig, stem)
