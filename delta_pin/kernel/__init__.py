"""The compiled kernel: one C++ library that serves the plant and the model-based controllers.

:mod:`.build` compiles, checks and loads it; :class:`KernelModel` hands it a Delta model;
:class:`ReducedTerms` evaluates a model's M and C w + G for computed torque. The plant that
runs on it is :class:`delta_pin.simulation.native.NativePlant`.
"""

from ..exceptions import KernelUnavailable
from .build import build_kernel, check_kernel, kernel_error, kernel_status, load_kernel
from .handle import KernelModel
from .reduced_terms import ReducedTerms

__all__ = ["KernelModel", "KernelUnavailable", "ReducedTerms", "build_kernel", "check_kernel",
           "kernel_error", "kernel_status", "load_kernel"]
