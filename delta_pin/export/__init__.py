"""Controllers exported as C for a robot's own loop (``delta-pin export``)."""

from .c_export import Export, c_name, export_controller, export_study_controller

__all__ = ["Export", "c_name", "export_controller", "export_study_controller"]
