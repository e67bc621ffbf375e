"""Dark corner lines, with and without simple-point removal.

The Cornell box solved once; display meshes with the seed's plain vertex average or the
restricted transfer, each with and without the removal of hidden simple points; the hybrid's
error near creases (a mask from the geometric-normal AOV, :func:`crease_mask`) and elsewhere.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import charts
from .. import metrics as M
from .common import aov, hybrid, png, reference, solve
from .config import TITLES


def _shift(a: np.ndarray, dy: int, dx: int, fill) -> np.ndarray:
    """``out[y, x] = a[y + dy, x + dx]`` (``fill`` outside)."""
    out = np.full_like(a, fill)
    H, W = a.shape[:2]
    out[max(-dy, 0):H - max(dy, 0), max(-dx, 0):W - max(dx, 0)] = \
        a[max(dy, 0):H - max(-dy, 0), max(dx, 0):W - max(-dx, 0)]
    return out


def crease_mask(normals: np.ndarray, cos_limit: float = 0.85, grow: int = 1) -> np.ndarray:
    """Pixels near a crease: a neighbour (8-connected, then grown by ``grow`` pixels) whose
    geometric normal differs by more than ``acos(cos_limit)``, both being surface hits.

    ``normals`` is the box-filtered geometric-normal AOV: a pixel straddling a crease averages
    its normals to a shorter vector, which marks it too.
    """
    n = np.asarray(normals, np.float64)
    length = np.linalg.norm(n, axis=2)
    valid = length > 0.5
    u = n / np.maximum(length, 1e-12)[..., None]
    m = valid & (length < cos_limit)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy or dx:
                v = _shift(valid, dy, dx, False)
                w = _shift(u, dy, dx, 0.0)
                m |= valid & v & ((u * w).sum(2) < cos_limit)
    for _ in range(grow):
        g = m.copy()
        for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            g |= _shift(m, dy, dx, False)
        m = g
    return m & valid


CORNER_VARIANTS = (("plain", "keep"), ("plain", "remove-hidden"), ("restricted", "keep"),
                   ("restricted", "remove-hidden"))


def compute_corners(out: Path, cfg: dict, base: dict) -> dict:
    from PIL import Image

    from ... import load_scene
    from ...display.meshes import MeshParams

    model = load_scene("cornell-box")
    ref = reference(model, base["res"], base["ref_spp"])
    mask = crease_mask(aov(model, base["res"], "geo_normal"))
    Image.fromarray((mask * 255).astype(np.uint8)).save(out / "crease-mask.png")
    res = solve(model, resolution=cfg["resolution"], sphere_radius=cfg["sphere_radius"])
    rows = []
    for transfer, simple in CORNER_VARIANTS:
        img, secs = hybrid(model, res, base["res"], cfg["spp"],
                            MeshParams(transfer=transfer, simple_points=simple))
        name = f"{transfer}-{simple}"
        png(img, out / f"{name}.png")
        rows.append({"transfer": transfer, "simple_points": simple, "name": name,
                     "mask": M.masked_metrics(img, ref["image"], mask, ref["variance"]),
                     "outside": M.masked_metrics(img, ref["image"], ~mask, ref["variance"]),
                     "image": M.all_metrics(img, ref["image"], ref["variance"]),
                     "seconds": secs})
    png(ref["image"], out / "reference.png")
    return {"rows": rows, "mask_pixels": int(mask.sum()), "resolution": cfg["resolution"]}


def plot_corners(d: dict, out: Path) -> list[str]:
    plt = charts.pyplot()
    rows = d["rows"]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8), dpi=110)
    names = [r["name"] for r in rows]
    y = np.arange(len(rows))
    axes[0].barh(y, [r["mask"]["brightness_ratio"] for r in rows], color="C0")
    axes[0].axvline(1.0, color="k", lw=0.8)
    axes[0].set_yticks(y, names, fontsize=7)
    axes[0].set_xlabel("mean brightness / reference, near creases")
    axes[1].barh(y - 0.2, [r["mask"]["relmse_vs_truth"] for r in rows], 0.4, color="C3",
                 label="near creases")
    axes[1].barh(y + 0.2, [r["outside"]["relmse_vs_truth"] for r in rows], 0.4, color="C7",
                 label="elsewhere")
    axes[1].set_yticks(y, [""] * len(rows))
    axes[1].set_xlabel("relMSE")
    axes[1].legend(fontsize=7)
    fig.suptitle(TITLES["corners"] + f" ({d['mask_pixels']} crease pixels)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "corners.png")
    plt.close(fig)
    panels = [(str(out / f"{r['name']}.png"), r["name"]) for r in rows]
    panels += [(str(out / "reference.png"), "reference"), (str(out / "crease-mask.png"), "mask")]
    return [str(out / "corners.png"),
            charts.image_grid(panels, out / "corners_stills.png", ncols=3)]


def verdict_corners(d: dict) -> str:
    by = {r["name"]: r for r in d["rows"]}
    seed, seed_rm = by["plain-keep"], by["plain-remove-hidden"]
    ours, ours_rm = by["restricted-keep"], by["restricted-remove-hidden"]

    def b(r):
        return r["mask"]["brightness_ratio"]

    return (f"Near creases the seed's plain vertex average is {b(seed):.3f}x the reference "
            f"({b(seed_rm):.3f}x after removing hidden simple points; relMSE "
            f"{seed['mask']['relmse_vs_truth']:.2e} -> {seed_rm['mask']['relmse_vs_truth']:.2e}); "
            f"the restricted transfer gives {b(ours):.3f}x ({b(ours_rm):.3f}x with removal, "
            f"relMSE {ours['mask']['relmse_vs_truth']:.2e}).")
