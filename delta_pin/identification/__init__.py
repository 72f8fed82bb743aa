"""Identification of a Delta's inertial and friction parameters from its logs."""

from .base import BaseParameters, base_parameters
from .regressor import ClosedChainRegressor, FrictionShape

__all__ = ["BaseParameters", "ClosedChainRegressor", "FrictionShape", "base_parameters"]
