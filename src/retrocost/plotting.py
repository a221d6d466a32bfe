"""Shared plotting helpers: one place for figure creation and styling.

Figures are `matplotlib.figure.Figure` objects created without pyplot, so a
long reproduce run keeps no global figure state; they display in notebooks and
save with ``fig.savefig``. Functions take ``ax=`` where that makes sense and
never call ``plt.show()``. matplotlib is imported by the first figure made,
not when this module is imported.
"""

from __future__ import annotations

import numpy as np

__all__ = ["new_figure", "plot_signals", "plot_table", "plot_bode", "rms_tail"]


def _figure(**kwargs):
    """A new `matplotlib.figure.Figure` (imports matplotlib on first use)."""
    from matplotlib.figure import Figure
    return Figure(**kwargs)


def new_figure(nrows: int = 1, ncols: int = 1, *, width: float = 7.0,
               height_per_row: float = 2.2, sharex: bool = True, **kwargs):
    """A Figure and its axes array of shape (nrows, ncols) (squeezed)."""
    fig = _figure(figsize=(width, max(2.5, height_per_row * nrows)), layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False, **kwargs)
    return fig, (axes[:, 0] if ncols == 1 else axes) if nrows * ncols > 1 else axes[0, 0]


def plot_signals(ax, t, data, *, label: str, ylabel: str | None = None, style: str = "-",
                 legend: bool = True, **kwargs):
    """Plot the columns of `data` (nsteps, n) against `t`, labelled ``label_i``."""
    data = np.asarray(data)
    if data.ndim == 1:
        data = data[:, None]
    lines = []
    for i in range(data.shape[1]):
        name = label if data.shape[1] == 1 else f"{label}$_{{{i + 1}}}$"
        lines += ax.plot(t, data[:, i], style, label=name, **kwargs)
    if ylabel:
        ax.set_ylabel(ylabel)
    if legend and 0 < data.shape[1] <= 8:
        ax.legend(loc="best", fontsize="small")
    ax.grid(True, alpha=0.3)
    return lines


def plot_table(rows: list[list], header: list[str], *, title: str | None = None):
    """A figure showing a table (for metric comparisons in the report)."""
    fig = _figure(figsize=(min(12, 1.6 + 1.7 * len(header)), 0.9 + 0.32 * (len(rows) + 1)),
                 layout="constrained")
    ax = fig.subplots()
    ax.axis("off")
    cells = [[_fmt(c) for c in row] for row in rows]
    table = ax.table(cellText=cells, colLabels=header, loc="center", cellLoc="center")
    table.auto_set_font_size(False)
    table.set_fontsize(9)
    table.scale(1.0, 1.3)
    if title:
        ax.set_title(title)
    return fig


def plot_bode(omega, responses: dict, *, title: str | None = None, marks=None,
              logx: bool = False, styles: dict | None = None):
    """Magnitude (log) and phase (deg) of complex responses over omega (rad/sample).

    `logx` puts frequency on a log axis; `styles` maps a label to a line format
    (e.g. ``{"truth": "k--"}``), so overlapping curves stay distinguishable.
    """
    fig, (ax_m, ax_p) = new_figure(2, 1, height_per_row=2.4)
    styles = styles or {}
    for label, H in responses.items():
        H = np.asarray(H)
        fmt = styles.get(label, "-")
        ax_m.semilogy(omega, np.abs(H), fmt, label=label)
        ax_p.plot(omega, np.degrees(np.unwrap(np.angle(H))), fmt, label=label)
    if logx:
        ax_m.set_xscale("log")
    for x in (marks if marks is not None else []):
        ax_m.axvline(x, color="r", lw=0.7, ls="--")
        ax_p.axvline(x, color="r", lw=0.7, ls="--")
    ax_m.set_ylabel("magnitude")
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("frequency (rad/sample)")
    ax_m.legend(fontsize="small")
    for ax in (ax_m, ax_p):
        ax.grid(True, alpha=0.3)
    if title:
        ax_m.set_title(title)
    return fig


def rms_tail(x, fraction: float = 0.2) -> float:
    """RMS of `x` (over all entries) on the last `fraction` of its rows."""
    x = np.asarray(x, dtype=float)
    n = x.shape[0]
    tail = x[n - max(1, int(round(fraction * n))):]
    return float(np.sqrt(np.mean(tail ** 2)))


def _fmt(value) -> str:
    if isinstance(value, (float, np.floating)):
        if value == 0 or 1e-3 <= abs(value) < 1e4:
            return f"{value:.4g}"
        return f"{value:.3e}"
    return str(value)
