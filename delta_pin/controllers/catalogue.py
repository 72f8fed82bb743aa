"""Named controllers: a label, its kind and the parameters it changes, and what it is.

The one source of the paper's controllers and of the labels a study names without a
table: the reproduction builds its runs from these labels (``delta-pin reproduce``), and a
study's ``controllers = ["virtual_sensor", ...]`` takes them as they are here.
"""

from __future__ import annotations

from dataclasses import dataclass

from .registry import KINDS, ControllerSpec

#: kt of the Fig. 9 run ("high kt", docs/reading-the-paper.md).
HIGH_KT = 0.9


@dataclass(frozen=True)
class NamedController:
    """A label a study or the reproduction can name: its kind, parameters and meaning."""

    label: str
    kind: str
    params: tuple[tuple[str, object], ...]
    description: str

    def spec(self) -> ControllerSpec:
        """The controller spec of this label."""
        return ControllerSpec(self.label, self.kind, self.params)


def _named(label: str, kind: str, description: str | None = None, **params: object
           ) -> NamedController:
    return NamedController(label, kind, tuple(params.items()),
                           description or KINDS[kind].description)


#: Every named controller, by label.
NAMED: dict[str, NamedController] = {c.label: c for c in (
    _named("pd_only", "pd"),
    _named("computed_torque_exact", "computed_torque",
           "computed torque with the plant's exact model and friction",
           model="exact", friction="exact"),
    _named("computed_torque_model", "computed_torque",
           "computed torque with the controller's (mismatched) model and the robot's "
           "declared friction", model="belief", friction="belief"),
    _named("computed_torque_lumped", "computed_torque",
           "computed torque with the paper's lumped model of the controller's parameters "
           "and the declared friction", model="lumped", friction="belief"),
    _named("computed_torque_no_friction", "computed_torque",
           "computed torque with the controller's model, friction unmodelled",
           model="belief", friction="none"),
    _named("virtual_sensor", "virtual_sensor",
           "the paper's virtual sensor: z2 as printed, adaptive gain"),
    _named("virtual_sensor_standard", "virtual_sensor",
           "virtual sensor with the standard z2, adaptive gain", z2_form="standard"),
    _named("virtual_sensor_k1", "virtual_sensor", "virtual sensor as printed, k = 1",
           adaptive=False),
    _named("virtual_sensor_standard_k1", "virtual_sensor",
           "virtual sensor, standard z2, k = 1", z2_form="standard", adaptive=False),
    _named("virtual_sensor_high_kt", "virtual_sensor",
           f"virtual sensor as printed, kt = {HIGH_KT} (Fig. 9)", kt=HIGH_KT),
    _named("sto_filtered", "sto_filtered"),
    _named("levant_third_order", "levant_third_order"),
    _named("linear_eso", "linear_eso"),
    _named("time_delay", "time_delay"),
)}


def named_spec(label: str) -> ControllerSpec:
    """The spec of a named label (:data:`NAMED`)."""
    return NAMED[label].spec()
