"""Result objects of whole-run helpers: arrays indexed (time, signal) and `.plot()`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._layout import ResultFrame, time_label
from .plotting import legend_outside, new_figure, plot_signals, plot_theta

__all__ = ["SimulationResult"]


@dataclass
class SimulationResult(ResultFrame):
    """Closed-loop run of `simulate`.

    Arrays are indexed (time, signal), SciPy's order (python-control's
    `TimeResponseData` uses (signal, time)).

    Attributes
    ----------
    time : ndarray, shape (nsteps,)
        In seconds (the plant's dt; samples when it is True).
    r, y, z : ndarray, shape (nsteps, lz)
        Command, plant output and performance z = y - r.
    u : ndarray, shape (nsteps, lu)
        Control commanded by the controller.
    u_applied : ndarray, shape (nsteps, lu)
        Control applied to the plant (differs from `u` under saturation).
    x : ndarray, shape (nsteps, nstates)
        Plant state at each sample (before the update).
    theta : ndarray, shape (nsteps, ltheta) or None
        Controller parameters after each step.
    diverged_at : int or None
        First sample at which the plant state, a signal or theta became
        non-finite or exceeded `retrocost.errors.DIVERGENCE_BOUND` (None if the
        run did not diverge). Rows from that sample on are NaN.

    Methods
    -------
    plot(title=None, logz=False)
        Figure of z (|z| on a log scale with `logz`), u (and the applied u under
        saturation) and theta.

    Examples
    --------
    >>> import numpy as np, control as ct, retrocost as rc
    >>> G = ct.ss([[0.3, 0.2], [0.1, 0.6]], [[0], [1]], [[1, 0]], 0, dt=1)
    >>> ctl = rc.RCAC(4, rc.markov_parameters(G, 2), integrator=True)
    >>> res = rc.simulate(G, ctl, r=np.ones(300))
    >>> res.z.shape, res.u.shape, res.nsteps
    ((300, 1), (300, 1), 300)
    >>> bool(abs(res.z[-50:]).max() < 1e-8)
    True
    >>> fig = res.plot(title="step command")
    """

    time: np.ndarray
    r: np.ndarray
    y: np.ndarray
    z: np.ndarray
    u: np.ndarray
    u_applied: np.ndarray
    x: np.ndarray
    theta: np.ndarray | None = None
    diverged_at: int | None = None

    @property
    def nsteps(self) -> int:
        return self.time.shape[0]

    def plot(self, *, title: str | None = None, logz: bool = False):
        """Figure with z, u (and the applied u when saturated) and theta."""
        nrows = 3 if self.theta is not None else 2
        fig, axes = new_figure(nrows, 1)
        t = self.time
        if logz:
            axes[0].semilogy(t, np.abs(self.z) + 1e-300)
            axes[0].set_ylabel("|z|")
            axes[0].grid(True, alpha=0.3)
        else:
            plot_signals(axes[0], t, self.z, label="z", ylabel="z")
        plot_signals(axes[1], t, self.u, label="u", ylabel="u")
        if not np.array_equal(self.u, self.u_applied):
            plot_signals(axes[1], t, self.u_applied, label="u applied", style="--")
        if self.theta is not None:
            plot_theta(axes[2], t, self.theta)
            for ax in axes[:2]:                # the same width as the theta panel
                legend_outside(ax, fontsize="x-small")
        axes[-1].set_xlabel(time_label(t))
        if title:
            axes[0].set_title(title)
        return fig
