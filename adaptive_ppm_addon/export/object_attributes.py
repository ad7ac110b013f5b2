"""The values of Attribute nodes of the Object, Instancer and View Layer types, per object.

Blender's rules (the Attribute node's manual page): the name is a custom property's or an RNA path to a
built-in property; an Object attribute is looked up in the object, then in its data (the mesh), custom
properties before built-in ones; an Instancer attribute first in the instancing particle system's settings
and object, then as an Object attribute; a View Layer attribute in the view layer, then the scene, then the
world. A value is an integer, float or boolean (grey), or an array of 1 to 4 of them (R, G, B, A in order
over 0, 0, 0, 1); a custom property of the name that is neither ends that datablock's search. No value
anywhere reads 0 in every output, alpha included. Not read: the instance attributes that Geometry Nodes
store on instances (Blender reads them for Instancer attributes; the depsgraph's Python API gives none).

Each distinct (type, name) the scene's programs read is a slot (ObjectRecord.attributes, OBJECT_ATTRIBUTES
of them); each object record holds its value of every slot as RGBA.
"""
from numbers import Real

import numpy as np

ZERO = (0.0, 0.0, 0.0, 0.0)


def _rgba(value):
    """RGBA of a property's value as Blender reads it for an attribute, or None if it is not one: a number
    is grey, an array of 1 to 4 numbers fills R, G, B, A in order over (0, 0, 0, 1)."""
    if isinstance(value, (bool, Real)):
        v = float(value)
        return (v, v, v, 1.0)
    if isinstance(value, str):
        return None
    try:
        items = list(value)
    except TypeError:
        return None
    if not 1 <= len(items) <= 4 or not all(isinstance(c, (bool, Real)) for c in items):
        return None
    rgba = [0.0, 0.0, 0.0, 1.0]
    rgba[:len(items)] = [float(c) for c in items]
    return tuple(rgba)


def _lookup(datablock, name):
    """RGBA of `name` on one datablock, or None: a custom property of that name decides (a value or none at
    all), else the RNA path."""
    if datablock is None or not name:
        return None
    try:
        if name in datablock.keys():
            return _rgba(datablock[name])
    except (TypeError, AttributeError):  # a datablock that keeps no custom properties
        pass
    try:
        return _rgba(datablock.path_resolve(name))
    except (ValueError, AttributeError, TypeError):
        return None


def _first(datablocks, name):
    """The first of the datablocks' values of `name`, or None."""
    for datablock in datablocks:
        found = _lookup(datablock, name)
        if found is not None:
            return found
    return None


def attribute_value(kind, name, instance, view_layer):
    """RGBA of the attribute (kind 'OBJECT', 'INSTANCER' or 'VIEW_LAYER') for a depsgraph object instance."""
    obj = instance.object
    if kind == 'VIEW_LAYER':
        scene = getattr(view_layer, "id_data", None)  # a view layer's owner is its scene
        found = _first((view_layer, scene, getattr(scene, "world", None)), name)
    else:
        found = None
        if kind == 'INSTANCER' and getattr(instance, "is_instance", False):
            system = getattr(instance, "particle_system", None)
            found = _first((getattr(system, "settings", None), getattr(instance, "parent", None)), name)
        if found is None:
            found = _first((obj, getattr(obj, "data", None)), name)
    return found if found is not None else ZERO


class AttributeSlots:
    """Collects, object by object, the attributes its materials read, and lays them out as slots."""

    def __init__(self, capacity):
        self.capacity = capacity
        self.per_object = []  # per object record: {(kind, name): rgba}

    def add_object(self, keys, instance, view_layer):
        self.per_object.append({key: attribute_value(*key, instance, view_layer) for key in keys})

    def _keys(self):
        return sorted(set().union(*self.per_object)) if self.per_object else []

    def slots(self):
        """{(kind, name): slot} of every attribute read, sorted; those past the capacity are left out."""
        return {key: slot for slot, key in enumerate(self._keys()[:self.capacity])}

    def dropped(self):
        """The (kind, name) of the attributes past the capacity (they read 0)."""
        return self._keys()[self.capacity:]

    def values(self, index, slots):
        """The (capacity, 4) attribute array of object record `index`."""
        out = np.zeros((self.capacity, 4), dtype=np.float32)
        for key, rgba in self.per_object[index].items():
            if key in slots:
                out[slots[key]] = rgba
        return out
