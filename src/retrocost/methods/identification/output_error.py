"""Batch output-error fit of a model refinement's parameters (the baseline).

The same known model, the same parameterization of the unknown subsystem and
the same data as a `ModelRefinement`, fitted offline by nonlinear least squares
(`scipy.optimize.least_squares`) on the output error

    min_theta  sum_k |y(k) - yhat(k; theta)|^2,

yhat the response of the refined model (`ModelRefinement.predict`) to the known
input record. This is the classical prediction-error method with an
output-error noise model: consistent under white measurement noise, but batch,
iterative and dependent on its initial guess.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize as so

from ..._validation import as_finite_vector, fail
from ...simulate import as_signal, check_limits
from .model_refinement import ModelRefinement

__all__ = ["output_error_fit", "OutputErrorResult"]

_HUGE = 1e100    # stands for a non-finite residual (its square sum stays finite)


@dataclass
class OutputErrorResult:
    """Result of `output_error_fit`.

    Attributes
    ----------
    theta : ndarray (ntheta,)
        Fitted parameters (same layout as ``ModelRefinement.estimates``).
    cost : float
        Half the sum of squared output errors at `theta`.
    nfev : int
        Number of model simulations.
    success : bool
    message : str
    """

    theta: np.ndarray
    cost: float
    nfev: int
    success: bool
    message: str


def output_error_fit(refinement: ModelRefinement, y, w=None, *, theta0=None, bounds=None,
                     x0=None, **kwargs) -> OutputErrorResult:
    """Fit the parameters of `refinement` to a record by output-error least squares.

    Parameters
    ----------
    refinement : ModelRefinement
        Supplies the known model, the parameterization and (by default) the
        bounds; its state is not used or changed.
    y : array_like (nsteps, ny)
        Measured output.
    w : array_like (nsteps, nw), optional
        Known input record (as given to ``refinement.run``).
    theta0 : array_like (ntheta,), optional
        Initial guess (default: the refinement's theta0, i.e. zeros, the same
        start as the online method).
    bounds : tuple (low, high), optional
        Bounds on theta (default: ``theta_limits`` or, for a parameter
        estimate, ``v_limits``; none otherwise).
    x0 : array_like (nx,), optional
        Initial model state (default: the refinement's x0).
    **kwargs
        Passed to `scipy.optimize.least_squares` (e.g. ``xtol``, ``max_nfev``).

    Returns
    -------
    OutputErrorResult
    """
    owner = "output_error_fit"
    if not isinstance(refinement, ModelRefinement):
        raise fail(owner, "refinement", "a ModelRefinement", type(refinement).__name__)
    n_th = refinement.ntheta
    Y = as_signal(owner, "y", y, None, refinement._mc.ny)
    if theta0 is None:
        # the online method's start: its theta0 for a subsystem (the engine's theta is
        # the subsystem's), zero for a parameter (v(0) = 0)
        th0 = np.zeros(n_th)
        if refinement.theta0 is not None and refinement.structure != "parameter":
            th0 = np.asarray(refinement.theta0, dtype=float).reshape(n_th).copy()
    else:
        th0 = as_finite_vector(owner, "theta0", theta0, n_th)
    if bounds is None:
        bounds = (refinement.theta_limits if refinement.structure != "parameter"
                  else refinement.v_limits)
    if bounds is None:
        lo, hi = np.full(n_th, -np.inf), np.full(n_th, np.inf)
    else:
        lo, hi = check_limits(owner, "bounds", bounds, n_th)
    if w is not None:
        mc = refinement._mc
        w = as_signal(owner, "w", w, Y.shape[0], mc.nw)
    if x0 is not None:
        x0 = as_finite_vector(owner, "x0", x0, refinement._mc.nx)
    # least_squares needs a strictly feasible start
    span = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
    th0 = np.clip(th0, lo + 1e-6 * span, hi - 1e-6 * span)

    def residual(theta):
        # trial points may make the refined model unstable: a huge finite residual
        # makes the solver reject the step instead of overflowing
        with np.errstate(over="ignore", invalid="ignore"):
            r = (refinement.predict(w, theta, nsteps=Y.shape[0], x0=x0) - Y).reshape(-1)
        return np.clip(np.nan_to_num(r, nan=_HUGE), -_HUGE, _HUGE)

    kwargs.setdefault("x_scale", "jac")
    sol = so.least_squares(residual, th0, bounds=(lo, hi), **kwargs)
    return OutputErrorResult(theta=sol.x, cost=float(sol.cost), nfev=int(sol.nfev),
                             success=bool(sol.success), message=str(sol.message))
