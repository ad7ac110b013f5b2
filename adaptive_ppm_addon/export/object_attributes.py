"""The values of Attribute nodes of the Object, Instancer and View Layer types, per object.

Blender's rules (the Attribute node's manual page): the name is a custom property's or an RNA path to a
built-in property; an Object attribute is looked up in the object, then in its data (the mesh), custom
properties before built-in ones; an Instancer attribute first in the instancing particle system's settings
and object, then as an Object attribute; a View Layer attribute in the view layer, then the scene, then the
world. A value is an integer, float or boolean, or a vector of 1 to 4 of them; anything else, or no such
property, reads 0 in every output, alpha included.

Each distinct (type, name) the scene's programs read is a slot (ObjectRecord.attributes, OBJECT_ATTRIBUTES
of them); each object record holds its value of every slot as RGBA.
"""
from numbers import Real

import numpy as np

ZERO = (0.0, 0.0, 0.0, 0.0)


def _rgba(value):
    """RGBA of a property's value as Blender reads it for an attribute, or None if it is not one."""
    if isinstance(value, bool) or isinstance(value, Real):
        v = float(value)
        return (v, v, v, 1.0)
    try:
        items = [float(c) for c in value]
    except (TypeError, ValueError):
        return None
    if not 1 <= len(items) <= 4:
        return None
    if len(items) == 1:
        return (items[0],) * 3 + (1.0,)
    return tuple(items + [0.0] * (3 - len(items)))[:3] + ((items[3],) if len(items) == 4 else (1.0,))


def _lookup(datablock, name):
    """RGBA of `name` on one datablock: a custom property first, then an RNA path; None if neither is one."""
    if datablock is None or not name:
        return None
    try:
        if name in datablock.keys():
            found = _rgba(datablock[name])
            if found is not None:
                return found
    except (TypeError, AttributeError):  # a datablock that keeps no custom properties
        pass
    try:
        return _rgba(datablock.path_resolve(name))
    except (ValueError, AttributeError, TypeError):
        return None


def _first(datablocks, name):
    for datablock in datablocks:
        found = _lookup(datablock, name)
        if found is not None:
            return found
    return ZERO


def attribute_value(kind, name, instance, view_layer):
    """RGBA of the attribute (kind 'OBJECT', 'INSTANCER' or 'VIEW_LAYER') for a depsgraph object instance."""
    obj = instance.object
    if kind == 'VIEW_LAYER':
        scene = getattr(view_layer, "id_data", None)  # a view layer's owner is its scene
        return _first((view_layer, scene, getattr(scene, "world", None)), name)
    own = (obj, getattr(obj, "data", None))
    if kind == 'INSTANCER' and getattr(instance, "is_instance", False):
        system = getattr(instance, "particle_system", None)
        instancer = (getattr(system, "settings", None), getattr(instance, "parent", None))
        found = _first(instancer, name)
        if found != ZERO or any(_lookup(d, name) is not None for d in instancer):
            return found
    return _first(own, name)


class AttributeSlots:
    """Collects, object by object, the attributes its materials read, and lays them out as slots."""

    def __init__(self, capacity):
        self.capacity = capacity
        self.per_object = []  # per object record: {(kind, name): rgba}

    def add_object(self, keys, instance, view_layer):
        self.per_object.append({key: attribute_value(*key, instance, view_layer) for key in keys})

    def slots(self):
        """{(kind, name): slot} of every attribute read, sorted; those past the capacity are left out."""
        keys = sorted(set().union(*self.per_object)) if self.per_object else []
        return {key: slot for slot, key in enumerate(keys[:self.capacity])}

    def dropped(self):
        keys = sorted(set().union(*self.per_object)) if self.per_object else []
        return keys[self.capacity:]

    def values(self, index, slots):
        """The (capacity, 4) attribute array of object record `index`."""
        out = np.zeros((self.capacity, 4), dtype=np.float32)
        for key, rgba in self.per_object[index].items():
            if key in slots:
                out[slots[key]] = rgba
        return out
