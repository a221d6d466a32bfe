"""Identification: model refinement, subsystem and block-structured identification."""

from ..._lazy import submodule_getattr
from .model_refinement import LinearOutputMap, ModelRefinement, ModelRefinementResult
from .output_error import OutputErrorResult, output_error_fit
from .subsystem import (SubsystemRegressor, SubsystemStructure, close_subsystem_loop,
                        closed_loop_arrays, simulate_ss)
from .block_baselines import BlockModel, bai_hammerstein, pem_wiener
from .hammerstein import HammersteinResult, identify_hammerstein, reconstruct_intermediate
from .linear_block import LinearBlockRCO, LinearBlockResult
from .static_map import StaticMap
from .symmetry import SymmetryResult, SymmetrySearch, symmetry_index, symmetry_search
from .wiener import WienerResult, identify_wiener
from .identified_model import IdentifiedModel, Stage
from .identify import identify
from .poly_map import PolynomialMap

__all__ = ["ModelRefinement", "ModelRefinementResult", "LinearOutputMap", "output_error_fit",
           "OutputErrorResult", "SubsystemRegressor", "SubsystemStructure",
           "close_subsystem_loop", "closed_loop_arrays", "simulate_ss",
           "identify_hammerstein", "HammersteinResult", "reconstruct_intermediate",
           "identify_wiener", "WienerResult", "LinearBlockRCO", "LinearBlockResult",
           "StaticMap", "symmetry_index", "symmetry_search", "SymmetrySearch",
           "SymmetryResult", "bai_hammerstein", "pem_wiener", "BlockModel", "identify",
           "IdentifiedModel", "Stage", "PolynomialMap"]

__getattr__ = submodule_getattr(__name__)    # submodules on first use (retrocost._lazy)
