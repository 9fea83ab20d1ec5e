"""Models in standard form: M(q) q̈ + C(q, q̇) q̇ + g(q) + ∂F/∂q̇ = B u + J(q)ᵀ f_env."""
from .lagrangian import from_energies, from_lagrangian_spec
from .library import LIBRARY, build_model
from .model import Limits, Model, christoffel_C

__all__ = ["Model", "Limits", "christoffel_C", "from_energies", "from_lagrangian_spec",
           "build_model", "LIBRARY"]
