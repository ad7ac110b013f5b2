"""Export of the evaluated Blender scene, one module per datablock kind."""
from .report import ExportError, ExportReport
from .scene import ExportedScene, export_scene

__all__ = ["ExportError", "ExportReport", "ExportedScene", "export_scene"]
