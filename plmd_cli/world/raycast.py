"""Embree ray casting (through embreex, the engine behind trimesh's fast ray queries).

One EmbreeScene is built per Scene and reused for every frame. `cast` returns the distance along
each (unit) ray and the index of the first triangle hit (-1 = no hit).
"""

from __future__ import annotations

import numpy as np

from plmd_cli.core.errors import PlmdError


class RayCaster:
    def __init__(self, triangles: np.ndarray) -> None:
        try:
            from embreex import mesh_construction, rtcore_scene
        except ImportError as e:  # pragma: no cover - embreex is a declared dependency
            raise PlmdError("the embedded simulator needs embreex; install it with `pip install embreex`.") from e
        self._scene = rtcore_scene.EmbreeScene()
        # Embree keeps a pointer to this buffer: hold a reference for the scene's lifetime.
        self._tris = np.ascontiguousarray(triangles, dtype=np.float32)
        mesh_construction.TriangleMesh(self._scene, self._tris)

    def cast(self, origins: np.ndarray, directions: np.ndarray, tfar=None) -> tuple[np.ndarray, np.ndarray]:
        o = np.ascontiguousarray(origins, dtype=np.float32)
        d = np.ascontiguousarray(directions, dtype=np.float32)
        if tfar is None:
            dists = None
        else:
            dists = np.array(np.broadcast_to(np.asarray(tfar, np.float32), (len(o),)), dtype=np.float32)  # writable copy
        res = self._scene.run(o, d, dists=dists, output=1)
        prim = np.where(res["geomID"] == -1, -1, res["primID"])  # geomID -1: the ray hit nothing
        return res["tfar"], prim
