"""Caustics under the glass sphere: what the hybrid misses.

``scenes/cornell-box-specular.xml``: the hybrid against the path tracer on the floor under the
glass sphere (a mask from the position and normal AOVs) and elsewhere, and the share of the
reference's light missing in the mask.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import charts
from .. import metrics as M
from .common import aov, hybrid, png, reference, solve
from .config import TITLES


def compute_caustics(out: Path, cfg: dict, base: dict) -> dict:
    from PIL import Image

    from ... import load_scene

    model = load_scene("cornell-box-specular")
    ref = reference(model, base["res"], base["ref_spp"])
    res = solve(model, resolution=cfg["resolution"], sphere_radius=cfg["sphere_radius"])
    img, secs = hybrid(model, res, base["res"], cfg["spp"])
    glass = model.shape("glass-sphere")
    c = glass.V.mean(0)
    radius = float(np.max(np.linalg.norm(glass.V - c, axis=1)))
    floor = model.shape("floor")
    y0 = float(floor.V[:, 1].mean())
    pos = aov(model, base["res"], "position", 1)
    nrm = aov(model, base["res"], "geo_normal", 1)
    on_floor = (np.abs(pos[..., 1] - y0) < 1e-3 * radius + 1e-4) & (nrm[..., 1] > 0.9)
    dist = np.hypot(pos[..., 0] - c[0], pos[..., 2] - c[2])
    mask = on_floor & (dist < 1.5 * radius)
    Image.fromarray((mask * 255).astype(np.uint8)).save(out / "caustic-mask.png")
    png(img, out / "discrad.png")
    png(ref["image"], out / "reference.png")
    Image.fromarray(M.signed_error_map_rgb(img, ref["image"], 0.5)).save(out / "signed-error.png")
    mm = M.masked_metrics(img, ref["image"], mask, ref["variance"])
    rest = M.masked_metrics(img, ref["image"], ~mask, ref["variance"])
    refm = ref["image"][mask].mean() if mask.any() else 0.0
    # the caustic: where the reference is brighter than the hybrid in the mask
    missing = float(np.clip(ref["image"][mask] - img[mask], 0, None).sum()
                    / max(ref["image"][mask].sum(), 1e-12)) if mask.any() else 0.0
    return {"mask": mm, "outside": rest, "image": M.all_metrics(img, ref["image"],
                                                                ref["variance"]),
            "missing_fraction_in_mask": missing, "reference_mean_in_mask": float(refm),
            "sphere_radius": radius, "seconds": secs, "solve_seconds": res.seconds["total"]}


def plot_caustics(d: dict, out: Path) -> list[str]:
    panels = [(str(out / f), t) for f, t in (("reference.png", "reference (path)"),
                                             ("discrad.png", "discrad hybrid"),
                                             ("signed-error.png", "signed error (red: too "
                                              "bright, blue: too dark)"),
                                             ("caustic-mask.png", "mask: floor under the "
                                              "glass sphere"))]
    return [charts.image_grid(panels, out / "caustics.png", ncols=4, title=TITLES["caustics"])]


def verdict_caustics(d: dict) -> str:
    m = d["mask"]
    return (f"Under the glass sphere ({m['pixels']} floor pixels) the hybrid is "
            f"{m['brightness_ratio']:.2f}x the path tracer's brightness and misses "
            f"{100 * d['missing_fraction_in_mask']:.0f}% of the light there (relMSE "
            f"{m['relmse_vs_truth']:.2e} in the mask, {d['outside']['relmse_vs_truth']:.2e} "
            f"elsewhere)" + (": the caustic is missing (radiosity treats the glass as black, and "
                             "the hybrid traces specular paths only from the camera)."
                             if d["missing_fraction_in_mask"] > 0.1 else "."))
