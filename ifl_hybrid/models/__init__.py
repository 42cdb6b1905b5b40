"""Learned inverse-dynamics models: the paper's BRNN, the hybrid prior + residual, fixed scaling."""

from ifl_hybrid.models.brnn import BRNN, HIDDEN, BiGRUFunction
from ifl_hybrid.models.hybrid import (
    MODEL_KINDS,
    BRNNModel,
    EncodedWindows,
    HybridModel,
    ModelConfig,
    Prediction,
    build_model,
    window_features,
)
from ifl_hybrid.models.scaling import MinMaxScaling, paper_scaling

__all__ = [
    "BRNN",
    "HIDDEN",
    "MODEL_KINDS",
    "BRNNModel",
    "BiGRUFunction",
    "EncodedWindows",
    "HybridModel",
    "MinMaxScaling",
    "ModelConfig",
    "Prediction",
    "build_model",
    "paper_scaling",
    "window_features",
]
