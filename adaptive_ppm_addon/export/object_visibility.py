"""An object's ray visibility as Cycles reads it: Object > Visibility > Ray Visibility (Camera,
Diffuse, Glossy, Transmission, Shadow), the holdout (the object's Mask > Holdout, or a holdout
collection of the view layer) and an indirect-only collection, which hides the object from camera
rays alone. An instance sees what both it and its instancer see, as in Cycles.

The engine keeps them per material row (MaterialRecord.visibility, holdout): the export gives each
(material, visibility) pair its own row. Volume Scatter has nothing to hide without volumes; the
shadow catcher is not built and is named.
"""
from dataclasses import dataclass

# Object types whose geometry renders (meshes, and what the depsgraph makes meshes of), and instancers.
RENDERED_TYPES = frozenset({'MESH', 'CURVE', 'SURFACE', 'META', 'FONT'})
# The rays of bounces: an emitter hidden from them still lights the scene in the engine (named).
BOUNCE_RAYS = frozenset({"RAY_DIFFUSE", "RAY_GLOSSY", "RAY_TRANSMISSION"})

# Object properties (Blender 3.0+) in the engine's RAY_* order.
RAY_PROPERTIES = (("visible_camera", "RAY_CAMERA"), ("visible_diffuse", "RAY_DIFFUSE"),
                   ("visible_glossy", "RAY_GLOSSY"), ("visible_transmission", "RAY_TRANSMISSION"),
                   ("visible_shadow", "RAY_SHADOW"))


@dataclass(frozen=True)
class ObjectVisibility:
    hidden: frozenset = frozenset()   # RAY_* names of the rays that do not see the object
    holdout: bool = False

    def bits(self, native):
        """The material record's visibility: the RAY_* bits of the rays that see it."""
        return sum(getattr(native, name) for _, name in RAY_PROPERTIES if name not in self.hidden)


DEFAULT = ObjectVisibility()


def _hidden_rays(obj):
    return {name for prop, name in RAY_PROPERTIES if not getattr(obj, prop, True)}


def object_visibility(instance, view_layer, report):
    """ObjectVisibility of a depsgraph object instance in the view layer being rendered."""
    obj = instance.object
    hidden = _hidden_rays(obj)
    holder = instance.parent if instance.is_instance and instance.parent is not None else obj
    if holder is not obj:
        hidden |= _hidden_rays(holder)
    original = holder.original
    holdout = bool(getattr(original, "is_holdout", False))
    if view_layer is not None and hasattr(original, "holdout_get"):
        holdout = holdout or original.holdout_get(view_layer=view_layer)
        if not holdout and original.indirect_only_get(view_layer=view_layer):
            hidden.add("RAY_CAMERA")  # Cycles: an indirect-only object is hidden from camera rays
    if getattr(obj, "is_shadow_catcher", False) or getattr(holder, "is_shadow_catcher", False):
        report.approximate('Object', obj.name, "shadow catcher not built: rendered as an ordinary object")
    return ObjectVisibility(frozenset(hidden), holdout)


def shows_visibility(obj):
    """Whether an object has the Ray Visibility the export reads: rendered geometry or a collection instancer."""
    return obj.type in RENDERED_TYPES or (obj.type == 'EMPTY' and obj.instance_type == 'COLLECTION')
