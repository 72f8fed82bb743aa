"""A Delta model handed to the compiled kernel: the C-side plant object and its buffers' pointers.

Both the plant (:class:`delta_pin.simulation.native.NativePlant`) and the controllers that
hold a model (:class:`delta_pin.kernel.ReducedTerms`, for computed torque) evaluate their
model through one :class:`KernelModel`; it lives below both.
"""

from __future__ import annotations

import ctypes

import numpy as np
import pinocchio as pin

from ..exceptions import KernelUnavailable
from ..robot.kinematics import SINGULARITY_CONDITION_BOUND
from ..robot.model import DeltaModel, require_regular_tree
from ..robot.parameters import FrictionParameters
from .build import kernel_error, load_kernel

_JOINT_TYPES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2, "JointModelPX": 3,
                "JointModelPY": 4, "JointModelPZ": 5, "JointModelRevoluteUnaligned": 6,
                "JointModelPrismaticUnaligned": 7}


def pointer(a: np.ndarray, ctype: type = ctypes.c_double) -> ctypes.Array:
    """A ctypes pointer to a contiguous array's data (keep the array alive)."""
    return a.ctypes.data_as(ctypes.POINTER(ctype))


def _se3(m: pin.SE3) -> np.ndarray:
    return np.concatenate([m.translation, m.rotation.reshape(-1)])


class KernelModel:
    """The kernel's copy of ``model`` (its tree, closures, actuators and ``friction``).

    Attributes:
        model: the :class:`DeltaModel`.
        friction: the friction law the kernel applies.
        lib: the loaded kernel.
        handle: the C plant object (freed with this object).

    Raises:
        KernelUnavailable: when the kernel cannot be built or a joint type is unsupported.
        ModelError: for a tree with massless links (its mass matrix is singular) when
            ``plant`` is True: the plant's accelerations factor the tree's mass matrix. The
            reduced terms alone (``plant`` False) need only the reduced M, which the lumped
            model has.

    """

    def __init__(self, model: DeltaModel, friction: FrictionParameters | None = None,
                 plant: bool = True) -> None:
        lib = load_kernel()
        if lib is None:
            raise KernelUnavailable(kernel_error() or "unknown reason")
        if plant:
            require_regular_tree(model)
        self.model = model
        self.friction = friction or FrictionParameters()
        m = model.model
        nj = m.njoints
        parents = np.array(m.parents, dtype=np.int32)
        types = np.zeros(nj, dtype=np.int32)
        axes = np.zeros((nj, 3))
        placements = np.zeros((nj, 12))
        inertias = np.zeros((nj, 10))
        for j in range(1, nj):
            joint = m.joints[j]
            name = joint.shortname()
            if name not in _JOINT_TYPES:
                raise KernelUnavailable(f"joint type {name} of {m.names[j]} is not supported")
            types[j] = _JOINT_TYPES[name]
            if "Unaligned" in name:
                axes[j] = joint.extract().axis
            placements[j] = _se3(m.jointPlacements[j])
            ine = m.inertias[j]
            sym = ine.inertia
            inertias[j] = [ine.mass, *ine.lever, sym[0, 0], sym[0, 1], sym[1, 1], sym[0, 2],
                           sym[1, 2], sym[2, 2]]
        cms = model.constraint_models
        j1 = np.array([c.joint1_id for c in cms], dtype=np.int32)
        j2 = np.array([c.joint2_id for c in cms], dtype=np.int32)
        p1 = np.array([_se3(c.joint1_placement) for c in cms])
        p2 = np.array([_se3(c.joint2_placement) for c in cms])
        act = np.asarray(model.idx_act, dtype=np.int32)
        gammas = np.array([getattr(self.friction, f"gamma{k}") for k in range(1, 7)])
        armature = np.ascontiguousarray(m.armature, dtype=float)
        frame = m.frames[model.platform_frame]
        platform_point = np.array(frame.placement.translation, dtype=float)
        self._keep = (parents, types, axes, placements, inertias, armature, j1, p1, j2, p2, act,
                      gammas, platform_point)
        handle = lib.dp_plant_create(nj, pointer(parents, ctypes.c_int),
                                     pointer(types, ctypes.c_int),
                                     pointer(axes, ctypes.c_double),
                                     pointer(placements, ctypes.c_double),
                                     pointer(inertias, ctypes.c_double),
                                     pointer(armature, ctypes.c_double), len(cms),
                                     pointer(j1, ctypes.c_int), pointer(p1, ctypes.c_double),
                                     pointer(j2, ctypes.c_int), pointer(p2, ctypes.c_double),
                                     pointer(act, ctypes.c_int), pointer(gammas, ctypes.c_double),
                                     int(frame.parentJoint),
                                     pointer(platform_point, ctypes.c_double))
        if not handle:
            raise KernelUnavailable("the kernel refused the model")
        self.lib, self.handle = lib, handle
        # The guard's bound: below it the kernel reports the passive block's exact rcond,
        # above it a certified lower bound may stand in (the same guard decisions).
        lib.dp_plant_set_rcond_floor(handle, 1.0 / SINGULARITY_CONDITION_BOUND)
        self.nv = m.nv

    def __del__(self) -> None:
        handle = getattr(self, "handle", None)
        if handle:
            self.lib.dp_plant_destroy(handle)
            self.handle = None
