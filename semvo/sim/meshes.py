"""Triangle meshes with per-triangle class, texture, tint and texture coordinates.

Local frames are z-up, metres. Every closed solid (box, blob) gets outward normals, so flat
shading can use `max(0, n . sun)` without knowing the viewing side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semvo.sim.textures import Texture

# box corners (unit cube 0..1) and faces as quads: (corner indices, outward axis)
_BOX_CORNERS = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], np.float64)
_BOX_FACES = (
    ((0, 1, 5, 4), (0, -1, 0)), ((1, 3, 7, 5), (1, 0, 0)), ((3, 2, 6, 7), (0, 1, 0)),
    ((2, 0, 4, 6), (-1, 0, 0)), ((4, 5, 7, 6), (0, 0, 1)), ((0, 2, 3, 1), (0, 0, -1)),
)
_BOX_FACE_CORNERS = np.array([face for face, _ in _BOX_FACES])  # [6, 4]: the 4 sides, top, bottom
_BOX_FACE_AXES = np.array([axis for _, axis in _BOX_FACES], np.float64)  # [6, 3]


@dataclass(frozen=True)
class Mesh:
    """N triangles.

    Attributes:
        triangles: [N, 3, 3] float32 vertex positions, metres.
        uv_m: [N, 3, 2] float32 texture coordinates of each vertex, metres on the surface.
        normals: [N, 3] float32 unit outward normals.
        class_ids: [N] uint8 class ids (sequences/classes.yaml).
        texture_ids: [N] uint8 `Texture` ids.
        tints: [N, 3] float32 colour multipliers applied to the texture.
    """

    triangles: np.ndarray
    uv_m: np.ndarray
    normals: np.ndarray
    class_ids: np.ndarray
    texture_ids: np.ndarray
    tints: np.ndarray

    def __len__(self) -> int:
        return len(self.triangles)

    def subset(self, keep: np.ndarray) -> Mesh:
        """The triangles where `keep` [N] bool is True."""
        return Mesh(self.triangles[keep], self.uv_m[keep], self.normals[keep], self.class_ids[keep],
                    self.texture_ids[keep], self.tints[keep])

    def transformed(self, R: np.ndarray, t: np.ndarray) -> Mesh:
        """The mesh moved by x -> R x + t (texture coordinates stay attached)."""
        R = np.asarray(R, np.float32)
        return Mesh((self.triangles @ R.T + np.asarray(t, np.float32)).astype(np.float32), self.uv_m,
                    (self.normals @ R.T).astype(np.float32), self.class_ids, self.texture_ids, self.tints)

    @staticmethod
    def concatenate(meshes: list[Mesh]) -> Mesh:
        meshes = [m for m in meshes if len(m)]
        if not meshes:
            return empty_mesh()
        return Mesh(*(np.concatenate([getattr(m, f) for m in meshes]) for f in
                      ("triangles", "uv_m", "normals", "class_ids", "texture_ids", "tints")))


def empty_mesh() -> Mesh:
    return Mesh(np.zeros((0, 3, 3), np.float32), np.zeros((0, 3, 2), np.float32),
                np.zeros((0, 3), np.float32), np.zeros(0, np.uint8), np.zeros(0, np.uint8),
                np.zeros((0, 3), np.float32))


def box_meshes(base_centres, sizes, class_ids, texture_ids, tints) -> Mesh:
    """K closed axis-aligned boxes at once (agent parts: all 6 faces, 12 triangles each, in the
    order of `MeshBuilder.add_box`): bottom face centres [K, 3] and sizes [K, 3] (m), class and
    texture ids [K], tints [K, 3]."""
    base_centres, sizes = np.asarray(base_centres, np.float64), np.asarray(sizes, np.float64)
    local = (_BOX_CORNERS[None] - [0.5, 0.5, 0.0]) * sizes[:, None, :]  # [K, 8, 3]
    corners, loc = (local + base_centres[:, None, :])[:, _BOX_FACE_CORNERS], local[:, _BOX_FACE_CORNERS]
    uv = np.empty(loc.shape[:3] + (2,))  # [K, 6, 4, 2]
    along = np.linalg.norm(loc[:, :4, 1, :2] - loc[:, :4, 0, :2], axis=2)
    uv[:, :4, :, 0] = along[..., None] * np.array([0.0, 1.0, 1.0, 0.0])
    uv[:, :4, :, 1] = loc[:, :4, :, 2] - local[:, None, None, 0, 2]
    uv[:, 4:] = loc[:, 4:, :, :2] - local[:, None, None, 0, :2]
    split = [[0, 1, 2], [0, 2, 3]]
    count = len(base_centres) * 12
    normals = np.broadcast_to(np.repeat(_BOX_FACE_AXES, 2, axis=0), (len(base_centres), 12, 3))
    return Mesh(corners[:, :, split].reshape(count, 3, 3).astype(np.float32),
                uv[:, :, split].reshape(count, 3, 2).astype(np.float32),
                normals.reshape(count, 3).astype(np.float32),
                np.repeat(np.asarray(class_ids, np.uint8), 12),
                np.repeat(np.asarray(texture_ids, np.uint8), 12),
                np.repeat(np.asarray(tints, np.float32), 12, axis=0))


def yaw_matrix(yaw: float) -> np.ndarray:
    """Rotation about +z by `yaw` radians, [3, 3]."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class MeshBuilder:
    """Collects quads, boxes and blobs, then `build()`s one Mesh."""

    def __init__(self):
        self._tris, self._uvs, self._normals = [], [], []
        self._classes, self._textures, self._tints = [], [], []

    def _add(self, tris: np.ndarray, uvs: np.ndarray, normals: np.ndarray, class_id: int,
             texture: Texture, tint) -> None:
        n = len(tris)
        self._tris.append(tris)
        self._uvs.append(uvs)
        self._normals.append(normals)
        self._classes.append(np.full(n, class_id, np.uint8))
        self._textures.append(np.full(n, int(texture), np.uint8))
        self._tints.append(np.tile(np.asarray(tint, np.float32), (n, 1)))

    def add_quad(self, corners, uv_m, class_id: int, texture: Texture, tint=(1.0, 1.0, 1.0),
                 outward=(0.0, 0.0, 1.0)) -> None:
        """A planar quad, corners [4, 3] in order around it, uv_m [4, 2]; normal along `outward`."""
        corners = np.asarray(corners, np.float64)
        uv_m = np.asarray(uv_m, np.float64)
        tris = corners[[[0, 1, 2], [0, 2, 3]]]
        uvs = uv_m[[[0, 1, 2], [0, 2, 3]]]
        normal = np.cross(corners[1] - corners[0], corners[2] - corners[0])
        normal /= np.linalg.norm(normal)
        if np.dot(normal, outward) < 0:
            normal = -normal
        self._add(tris, uvs, np.tile(normal, (2, 1)), class_id, texture, tint)

    def add_rect(self, x0: float, y0: float, x1: float, y1: float, z: float, class_id: int,
                 texture: Texture, tint=(1.0, 1.0, 1.0)) -> None:
        """An axis-aligned horizontal rectangle facing up, world-planar texture coordinates."""
        corners = [[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]]
        self.add_quad(corners, [c[:2] for c in corners], class_id, texture, tint)

    def add_box(self, base_centre, size, yaw: float, class_id: int, texture: Texture,
                tint=(1.0, 1.0, 1.0), top_texture: Texture | None = None, top_class: int | None = None,
                bottom: bool = False) -> None:
        """A box standing on `base_centre` (x, y, z of the bottom face centre), size (lx, ly, lz)
        along its own axes, turned by `yaw` about z. Side texture coordinates start at the box's
        corner (windows line up with the facade); the top may use another texture and class."""
        size = np.asarray(size, np.float64)
        local = (_BOX_CORNERS - [0.5, 0.5, 0.0]) * size
        R = yaw_matrix(yaw)
        world = local @ R.T + np.asarray(base_centre, np.float64)
        faces = _BOX_FACE_CORNERS if bottom else _BOX_FACE_CORNERS[:5]
        axes = _BOX_FACE_AXES[:len(faces)]
        corners, loc = world[faces], local[faces]  # [F, 4, 3]
        uv = np.empty(loc.shape[:2] + (2,))
        # sides: u along the face from its first corner, v up from the box's bottom
        along = np.linalg.norm(loc[:4, 1, :2] - loc[:4, 0, :2], axis=1)
        uv[:4, :, 0] = along[:, None] * np.array([0.0, 1.0, 1.0, 0.0])
        uv[:4, :, 1] = loc[:4, :, 2] - local[0, 2]
        uv[4:] = loc[4:, :, :2] - local[0, :2]  # top (and bottom): planar from the box's corner
        tris = corners[:, [[0, 1, 2], [0, 2, 3]]].reshape(-1, 3, 3)
        uvs = uv[:, [[0, 1, 2], [0, 2, 3]]].reshape(-1, 3, 2)
        normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        normals *= np.where(np.sum(normals * (axes @ R.T), axis=1) < 0, -1.0, 1.0)[:, None]
        normals = np.repeat(normals, 2, axis=0)
        self._add(tris[:8], uvs[:8], normals[:8], class_id, texture, tint)
        self._add(tris[8:], uvs[8:], normals[8:], class_id if top_class is None else top_class,
                  top_texture or texture, tint)

    def add_blob(self, centre, radii, rng: np.random.Generator, class_id: int, texture: Texture,
                 tint=(1.0, 1.0, 1.0), roughness: float = 0.18) -> None:
        """A lumpy ellipsoid (tree crown, bush): a twice-subdivided octahedron with radial jitter."""
        verts, faces = _sphere()
        scale = 1.0 + roughness * rng.uniform(-1.0, 1.0, len(verts))
        points = verts * scale[:, None] * np.asarray(radii, np.float64) + np.asarray(centre, np.float64)
        tris = points[faces]
        normals = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
        normals /= np.linalg.norm(normals, axis=1, keepdims=True) + 1e-12
        outward = tris.mean(axis=1) - np.asarray(centre, np.float64)
        normals *= np.sign(np.sum(normals * outward, axis=1))[:, None]
        dominant = np.argmax(np.abs(normals), axis=1)
        keep = np.array([[1, 2], [0, 2], [0, 1]])[dominant]
        uvs = np.take_along_axis(tris, np.repeat(keep[:, None, :], 3, axis=1), axis=2)
        self._add(tris, uvs, normals, class_id, texture, tint)

    def add_mesh(self, mesh: Mesh) -> None:
        if not len(mesh):
            return
        self._tris.append(mesh.triangles)
        self._uvs.append(mesh.uv_m)
        self._normals.append(mesh.normals)
        self._classes.append(mesh.class_ids)
        self._textures.append(mesh.texture_ids)
        self._tints.append(mesh.tints)

    def build(self) -> Mesh:
        if not self._tris:
            return empty_mesh()
        return Mesh(np.concatenate(self._tris).astype(np.float32),
                    np.concatenate(self._uvs).astype(np.float32),
                    np.concatenate(self._normals).astype(np.float32),
                    np.concatenate(self._classes), np.concatenate(self._textures),
                    np.concatenate(self._tints).astype(np.float32))


def _sphere() -> tuple[np.ndarray, np.ndarray]:
    """Unit sphere: vertices [V, 3] and faces [F, 3] (octahedron subdivided twice, 128 faces)."""
    verts = [np.array(v, np.float64) for v in
             ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1))]
    faces = [(0, 2, 4), (2, 1, 4), (1, 3, 4), (3, 0, 4), (2, 0, 5), (1, 2, 5), (3, 1, 5), (0, 3, 5)]
    for _ in range(2):
        cache: dict = {}

        def midpoint(a: int, b: int, cache: dict = cache) -> int:
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = verts[a] + verts[b]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        new_faces = []
        for a, b, c in faces:
            ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
            new_faces += [(a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca)]
        faces = new_faces
    return np.array(verts), np.array(faces)
