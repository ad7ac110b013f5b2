"""Meshes read from Blender, kept between exports of one viewport session so that moving an
object, editing a material or turning the view re-reads no mesh.

Keys are the evaluated geometry's pointer (instances of one geometry share it) and whether its
tangents were read (normal maps ask for them); an entry
remembers which objects used it, so that a geometry update of an object drops exactly its
entries. An export also drops the entries it did not use (deleted or hidden objects, and
geometry Blender re-evaluated into a new block).
"""


class GeometryCache:
    def __init__(self):
        self._arrays = {}  # key -> MeshArrays (or None: no mesh)
        self._users = {}   # key -> names of the objects that used it
        self._used = set()
        self.reads = 0     # meshes read from Blender, all exports

    def __len__(self):
        return len(self._arrays)

    def begin_export(self):
        self._used = set()

    def get(self, key, object_name, read):
        """The arrays of `key`, read with read() the first time."""
        self._used.add(key)
        self._users.setdefault(key, set()).add(object_name)
        if key not in self._arrays:
            self._arrays[key] = read()
            self.reads += 1
        return self._arrays[key]

    def end_export(self):
        for key in [k for k in self._arrays if k not in self._used]:
            del self._arrays[key]
            self._users.pop(key, None)

    def forget_objects(self, object_names):
        """Drop the geometry of these objects (their geometry changed)."""
        names = set(object_names)
        for key in [k for k, users in self._users.items() if users & names]:
            self._arrays.pop(key, None)
            del self._users[key]

    def memory_bytes(self):
        return sum(a.positions.nbytes + a.triangles.nbytes + (a.tangents.nbytes if a.tangents is not None else 0)
                   for a in self._arrays.values() if a is not None)
