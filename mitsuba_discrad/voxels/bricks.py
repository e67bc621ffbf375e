"""Sparse occupancy of the voxel grid for ray marching: a two-level brick map.

The grid (:class:`~mitsuba_discrad.voxelize.Grid`, ``dims`` voxels) is cut into *bricks* of
``B^3 = 8^3`` voxels.  Two levels are stored:

* ``coarse`` — a dense array over the ``ceil(dims / 8)`` bricks: the slot of the brick in the
  fine table, or ``-1`` for an empty brick (4 bytes per 512 voxels);
* ``start``, ``count`` — for every *non-empty* brick only, a dense table of its 512 voxels: the
  index of the first element in that voxel (elements are sorted by voxel key, so a voxel's
  elements are the contiguous range ``start .. start + count``) and how many there are.

Why this and not the seed's octree.  A ray march asks two questions at every step: "is this voxel
occupied, and by which elements?" and "how far can I jump through empty space?".  With two levels
the first is two dependent gathers (coarse slot, then the voxel's entry) whatever the resolution,
where an octree needs ``log2(resolution)`` dependent pointer-chasing steps from the root (or a
stack to restart from a parent); and an empty 8^3 region is crossed in *one* step of the coarse
DDA, which is where most of a ray's length is spent in architectural scenes (rooms are empty
inside, surfaces are thin).  An octree skips larger empty cubes, but only after walking down to
them; at the resolutions this package uses (``dims`` up to a few hundred, i.e. a coarse level of
at most ~50^3 bricks) a two-level map is within a small factor of the octree's step count, its
memory stays proportional to the surface (a surface of ``n`` voxels touches about ``n / 8^2 *
few`` bricks, each costing 512 entries of 8 bytes), and every lookup is branch-free and regular,
which is what a vectorised (SIMD, Dr.Jit) march needs.  A hashed grid gives O(1) lookups too but
no cheap empty-space skipping; sorted Morton codes need a binary search per lookup.

The structure is pure numpy; :mod:`mitsuba_discrad.transport.sphere` uploads its arrays and
marches them with a two-level 3D DDA in a Dr.Jit kernel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .voxelize import Elements, Grid

#: log2 of the brick edge (bricks of 8^3 voxels).
BRICK_LOG2 = 3
BRICK = 1 << BRICK_LOG2
BRICK_CELLS = BRICK**3


@dataclass
class BrickMap:
    """Two-level sparse occupancy of a voxel grid.

    Attributes
    ----------
    grid : Grid
        The voxel grid (``dims`` voxels).
    bdims : (3,) int64
        Bricks per axis, ``ceil(dims / 8)``.
    coarse : (bx * by * bz,) int32
        Slot of each brick in the fine table (``-1``: empty), brick ``(a, b, c)`` at
        ``(a * by + b) * bz + c``.
    start : (slots * 512,) int32
        Per voxel of a non-empty brick: index of its first element (``-1``: empty voxel).  The
        voxel ``(x, y, z)`` of slot ``s`` is entry ``s * 512 + ((x % 8) * 8 + y % 8) * 8 + z % 8``.
    count : (slots * 512,) int32
        Number of elements in that voxel (0 for empty voxels).
    """

    grid: Grid
    bdims: np.ndarray
    coarse: np.ndarray
    start: np.ndarray
    count: np.ndarray

    @classmethod
    def build(cls, els: Elements) -> BrickMap:
        """Brick map of the elements' voxels (``els`` must be sorted by voxel key)."""
        grid = els.grid
        dims = np.asarray(grid.dims, np.int64)
        bdims = -(-dims // BRICK)
        keys, first, cnt = np.unique(els.key, return_index=True, return_counts=True)
        ijk = grid.unkey(keys)
        bijk = ijk >> BRICK_LOG2
        bkey = (bijk[:, 0] * bdims[1] + bijk[:, 1]) * bdims[2] + bijk[:, 2]
        bricks, slot_of = np.unique(bkey, return_inverse=True)
        coarse = np.full(int(np.prod(bdims)), -1, np.int32)
        coarse[bricks] = np.arange(len(bricks), dtype=np.int32)
        local = cls.local_index(ijk)
        cell = slot_of.astype(np.int64) * BRICK_CELLS + local
        start = np.full(len(bricks) * BRICK_CELLS, -1, np.int32)
        count = np.zeros(len(bricks) * BRICK_CELLS, np.int32)
        start[cell] = first
        count[cell] = cnt
        return cls(grid, bdims, coarse, start, count)

    @staticmethod
    def local_index(ijk: np.ndarray) -> np.ndarray:
        """Index (n,) of voxels (n, 3) inside their brick, in ``[0, 512)``."""
        loc = np.asarray(ijk, np.int64) & (BRICK - 1)
        return (loc[..., 0] * BRICK + loc[..., 1]) * BRICK + loc[..., 2]

    def brick_key(self, bijk: np.ndarray) -> np.ndarray:
        """Linear index (n,) into ``coarse`` of brick coordinates (n, 3)."""
        bijk = np.asarray(bijk, np.int64)
        return (bijk[..., 0] * self.bdims[1] + bijk[..., 1]) * self.bdims[2] + bijk[..., 2]

    def lookup(self, ijk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Elements of voxels ``ijk`` (n, 3): ``(start, count)``, each (n,) int64.

        ``start`` is ``-1`` and ``count`` 0 for empty voxels and voxels outside the grid.
        """
        ijk = np.atleast_2d(np.asarray(ijk, np.int64))
        inside = np.all((ijk >= 0) & (ijk < self.grid.dims), axis=-1)
        safe = np.where(inside[:, None], ijk, 0)
        slot = np.where(inside, self.coarse[self.brick_key(safe >> BRICK_LOG2)], -1)
        cell = np.maximum(slot, 0).astype(np.int64) * BRICK_CELLS + self.local_index(safe)
        ok = slot >= 0
        start = np.where(ok, self.start[cell], -1).astype(np.int64)
        count = np.where(ok, self.count[cell], 0).astype(np.int64)
        return start, count

    @property
    def bricks(self) -> int:
        """Number of non-empty bricks."""
        return len(self.start) // BRICK_CELLS

    def memory_bytes(self) -> int:
        return int(self.coarse.nbytes + self.start.nbytes + self.count.nbytes)

    def stats(self) -> dict:
        total = int(np.prod(self.bdims))
        return {"bricks": self.bricks, "bricks_total": total,
                "brick_fill": self.bricks / max(total, 1),
                "brick_map_bytes": self.memory_bytes()}
