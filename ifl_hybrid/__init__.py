"""ifl_hybrid: federated learning of robot-arm inverse dynamics, physics prior + learned residual."""

__version__ = "0.1.0"
