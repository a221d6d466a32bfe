"""retrocost: retrospective-cost methods for estimation, identification and control.

The engine (`retrocost.core`) is one adaptive subsystem tuned by a retrospective
cost; every method is a thin layer on it (DESIGN.md). Public names live here.
"""

from . import core, datasets, systems
from .core import AdaptiveSubsystem, TargetFilter, markov_parameters
from .methods.control import (RCAC, AdaptivePID, FixedPID, RCACAugmentation, TwoStepRCAC,
                              tune_pid_ise)
from .methods.corrected_model import CorrectedModel, CorrectedModelResult
from .batch import BatchCorrectedModelResult, BatchSimulationResult, run_batch, simulate_batch
from .methods.estimation.baselines import DirectInversion, GillijnsDeMoorFilter
from .methods.estimation.fir_inverse import FIRPartialInverse, fir_partial_inverse
from .methods.estimation.input_reconstruction import (InputReconstructionResult,
                                                      InputReconstructor,
                                                      recon_rel_error_tail)
from .methods.identification.sei_refinement import SEIFilmRefinement, SEIRefinementResult
from .results import SimulationResult
from .simulate import simulate
from .methods.estimation import AdaptiveStateEstimator, StateEstimateResult
from .montecarlo import monte_carlo, run_seed
from .methods.identification import ModelRefinement, ModelRefinementResult, output_error_fit
from .methods.identification import (HammersteinResult, LinearBlockRCO, StaticMap,
                                     SymmetrySearch, WienerResult, bai_hammerstein,
                                     identify_hammerstein, identify_wiener, pem_wiener,
                                     symmetry_search)
from .methods.identification import IdentifiedModel, PolynomialMap, Stage, identify

__version__ = "0.1.0"

__all__ = [
    # engine and helpers
    "core", "systems", "AdaptiveSubsystem", "TargetFilter", "markov_parameters",
    "SimulationResult", "simulate", "CorrectedModel", "CorrectedModelResult",
    # ch. IX control
    "RCAC", "TwoStepRCAC",
    # ch. II input reconstruction
    "fir_partial_inverse", "FIRPartialInverse", "InputReconstructor",
    "InputReconstructionResult", "recon_rel_error_tail", "DirectInversion",
    "GillijnsDeMoorFilter",
    # ch. VI battery
    "SEIFilmRefinement", "SEIRefinementResult",
    # ch. XI adaptive PID
    "AdaptivePID", "FixedPID", "tune_pid_ise",
    # ch. VIII state estimation
    "AdaptiveStateEstimator", "StateEstimateResult",
    # ch. X missile, Monte Carlo
    "RCACAugmentation", "monte_carlo", "run_seed",
    # ch. IV-V model refinement
    "ModelRefinement", "ModelRefinementResult", "output_error_fit",
    # performance: batched runs (docs/performance.md)
    "simulate_batch", "run_batch", "BatchSimulationResult", "BatchCorrectedModelResult",
    # ch. III, VII block-structured identification
    "identify_hammerstein", "identify_wiener", "HammersteinResult", "WienerResult",
    "LinearBlockRCO", "StaticMap", "SymmetrySearch", "symmetry_search", "bai_hammerstein",
    "pem_wiener",
    # measured data: identification pipeline and shipped records
    "identify", "IdentifiedModel", "Stage", "PolynomialMap", "datasets",
]
