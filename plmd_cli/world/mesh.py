"""Mesh primitives shared by every scene source: boxes, a triangle collector, textures, sampling.

A scene mesh is a triangle soup with three per-face arrays: instance id (0 = structure), material
(an index into the texture atlas: STRUCTURE_MATERIALS first, then one texture per instance) and
the yaw of the face's texture frame. `MeshBuilder` collects them; `make_textures` draws the atlas;
`sample_triangles` / `sample_edges` turn triangles into points for rasterising on a grid.
"""

from __future__ import annotations

import math

import numpy as np

TEXTURE_SIZE = 32

STRUCTURE_MATERIALS = ("wall", "floor_wood", "floor_tile", "ceiling", "floor_carpet")


_UNIT_BOX_TRIS = np.array(
    [
        [0, 2, 1], [0, 3, 2],  # bottom z0 (faces down)
        [4, 5, 6], [4, 6, 7],  # top z1
        [0, 1, 5], [0, 5, 4],  # y0
        [2, 3, 7], [2, 7, 6],  # y1
        [1, 2, 6], [1, 6, 5],  # x1
        [3, 0, 4], [3, 4, 7],  # x0
    ]
)


def box_triangles(box, yaw: float = 0.0, offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    """(12, 3, 3) triangles of an axis-aligned local box (x0, y0, z0, x1, y1, z1), rotated by yaw about z."""
    x0, y0, z0, x1, y1, z1 = box
    corners = np.array(
        [[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0], [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]],
        dtype=np.float64,
    )
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    corners = corners @ rot.T + np.asarray(offset, dtype=np.float64)
    return corners[_UNIT_BOX_TRIS]


class MeshBuilder:
    """Collects triangles with per-face instance id, material and texture-frame yaw."""

    def __init__(self) -> None:
        self.tris: list[np.ndarray] = []
        self.inst: list[np.ndarray] = []
        self.mat: list[np.ndarray] = []
        self.yaw: list[np.ndarray] = []

    def add(self, tris: np.ndarray, instance: int, material: int, yaw: float = 0.0) -> None:
        n = len(tris)
        self.tris.append(np.asarray(tris, dtype=np.float64))
        self.inst.append(np.full(n, instance, np.int32))
        self.mat.append(np.full(n, material, np.int32))
        self.yaw.append(np.full(n, yaw, np.float64))

    def add_box(self, box, instance: int, material: int, yaw: float = 0.0, offset=(0.0, 0.0, 0.0)) -> None:
        self.add(box_triangles(box, yaw, offset), instance, material, yaw)

    def add_quad(self, corners, instance: int, material: int) -> None:
        c = np.asarray(corners, dtype=np.float64)
        self.add(np.stack([c[[0, 1, 2]], c[[0, 2, 3]]]), instance, material)

    def add_faces(self, tris: np.ndarray, instances: np.ndarray, materials: np.ndarray) -> None:
        """Triangles with an instance id and a material each (texture yaw 0)."""
        self.tris.append(np.asarray(tris, dtype=np.float64))
        self.inst.append(np.asarray(instances).astype(np.int32))
        self.mat.append(np.asarray(materials).astype(np.int32))
        self.yaw.append(np.zeros(len(tris)))

    def arrays(self):
        return (np.concatenate(self.tris), np.concatenate(self.inst), np.concatenate(self.mat), np.concatenate(self.yaw))


def make_textures(n_instances: int, seed: int) -> np.ndarray:
    """(len(STRUCTURE_MATERIALS) + n_instances, 32, 32, 3) uint8 texture atlas.

    Structure materials are low-contrast; each instance gets its own random block pattern over a
    random base colour, so keypoints (ORB/SIFT) on one instance do not match another.
    """
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x7E47]))
    n_struct = len(STRUCTURE_MATERIALS)
    tex = np.zeros((n_struct + n_instances, TEXTURE_SIZE, TEXTURE_SIZE, 3), np.float32)
    base = {"wall": (215, 210, 198), "floor_wood": (150, 110, 75), "floor_tile": (190, 190, 185),
            "ceiling": (235, 235, 235), "floor_carpet": (120, 125, 140)}
    for i, name in enumerate(STRUCTURE_MATERIALS):
        noise = rng.normal(0, 6 if name != "floor_tile" else 3, (TEXTURE_SIZE, TEXTURE_SIZE, 1))
        tex[i] = np.asarray(base[name], np.float32) + noise
        if name == "floor_wood":  # planks: bands of slightly different tone
            tex[i] += np.repeat(rng.normal(0, 12, (8, 1, 1)), 4, 0)
        if name == "floor_tile":  # grout lines
            tex[i][::16, :, :] -= 45
            tex[i][:, ::16, :] -= 45
    for k in range(n_instances):
        hsv_base = rng.uniform(40, 220, 3)
        # coarse blocks (8 cm) give keypoints at their corners; a few bright / dark marks make
        # the pattern unique and non-repeating within one 64 cm tile.
        blocks = rng.uniform(-70, 70, (8, 8, 3))
        pattern = np.kron(blocks, np.ones((4, 4, 1)))
        fine = rng.normal(0, 14, (TEXTURE_SIZE, TEXTURE_SIZE, 3))
        for _ in range(6):
            r, c = rng.integers(0, TEXTURE_SIZE - 3, 2)
            pattern[r : r + 3, c : c + 3] = rng.choice([-110.0, 110.0])
        tex[n_struct + k] = hsv_base + pattern + fine
    return np.clip(tex, 0, 255).astype(np.uint8)


# ---------------------------------------------------------------- sampling


def sample_triangles(tris: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Points covering each triangle at most `spacing` apart along its two edges from vertex 0,
    and their triangle index. Point count follows the area, so thin triangles stay cheap."""
    if len(tris) == 0:
        return np.zeros((0, 3)), np.zeros(0, np.int64)
    e1 = tris[:, 1] - tris[:, 0]
    e2 = tris[:, 2] - tris[:, 0]
    ka = np.clip(np.ceil(np.linalg.norm(e1, axis=1) / spacing), 1, 4000).astype(np.int64)
    kb = np.clip(np.ceil(np.linalg.norm(e2, axis=1) / spacing), 1, 4000).astype(np.int64)
    counts = (ka + 1) * (kb + 1)
    tri = np.repeat(np.arange(len(tris)), counts)
    start = np.repeat(np.cumsum(counts) - counts, counts)
    j = np.arange(len(tri)) - start
    a = (j // (kb[tri] + 1)) / ka[tri]
    b = (j % (kb[tri] + 1)) / kb[tri]
    keep = a + b <= 1.0 + 1e-9
    tri, a, b = tri[keep], a[keep], b[keep]
    pts = tris[tri, 0] + a[:, None] * e1[tri] + b[:, None] * e2[tri]
    return pts, tri


def sample_edges(tris: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Points along the three edges of each triangle (enough for vertical faces, whose
    top-down footprint is a segment), and their triangle index."""
    if len(tris) == 0:
        return np.zeros((0, 3)), np.zeros(0, np.int64)
    pts, idx = [], []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        e = tris[:, b] - tris[:, a]
        k = np.clip(np.ceil(np.linalg.norm(e[:, :2], axis=1) / spacing), 1, 4000).astype(np.int64)
        tri = np.repeat(np.arange(len(tris)), k + 1)
        start = np.repeat(np.cumsum(k + 1) - (k + 1), k + 1)
        t = (np.arange(len(tri)) - start) / k[tri]
        pts.append(tris[tri, a] + t[:, None] * e[tri])
        idx.append(tri)
    return np.concatenate(pts), np.concatenate(idx)
