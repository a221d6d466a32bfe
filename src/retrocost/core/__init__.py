"""The retrospective-cost engine: filters, regressors, solvers, kernels."""

from .adaptive_subsystem import AdaptiveSubsystem, weight_factor
from .lti import DiscreteSS, as_discrete_ss, markov_parameters, mimo_tf
from .model_copy import LinearModelCopy, NonlinearModelCopy, as_model_copy, rk4
from .pid_regressor import PIDRegressor
from .regressors import DenseRegressor, Regressor, diagonal_structure, kron_structure
from .online_target_filter import OnlineTargetFilter
from .packed_state import PackedLayout
from .target_filter import AdaptiveTargetFilter, TargetFilter

__all__ = ["AdaptiveSubsystem", "weight_factor", "DiscreteSS", "as_discrete_ss",
           "markov_parameters", "mimo_tf", "LinearModelCopy", "NonlinearModelCopy",
           "as_model_copy", "rk4", "DenseRegressor", "Regressor", "kron_structure",
           "diagonal_structure",
           "TargetFilter", "AdaptiveTargetFilter", "OnlineTargetFilter", "PackedLayout", "PIDRegressor"]
