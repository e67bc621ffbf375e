"""Shadows at coarse resolution: a small sphere on a diffuse floor under a spot light.

The scene (:func:`spot_shadow_xml`): a 5 m x 5 m diffuse floor, a sphere of radius
``cfg["object_radius"]`` resting on it, one ``spot`` emitter above and to the side, no other
light (an open, dark stage), the camera looking at the sphere's shadow.  Per solve resolution
``r`` (``cfg["resolutions"]``): the default solve (``Params(resolution=r)``) + display meshes,
then the hybrid in two modes, ``radiosity`` (``direct="radiosity", gather=0``, ``cfg["spp"]``)
and ``defaults`` (``discrad render``'s defaults: :data:`~...render.images.DEFAULT_DIRECT`,
``DEFAULT_GATHER``, ``DEFAULT_SPP``, denoised when OIDN is available).

The shadow mask is geometric (:func:`shadow_mask`): floor pixels (position AOV) where the
direct light alone (Mitsuba's ``direct`` integrator) is below ``cfg["shadow_fraction"]`` of
the direct light of the same scene without the sphere; the lit ring: floor pixels within
``cfg["ring_px"]`` pixels of the mask whose direct light is at least 90% of the unoccluded one.
The shadow's contrast C = mean(L in mask) / mean(L in ring), for the reference (path) and each
image; relMSE (reference noise removed) in the mask and over the image.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .. import charts
from .. import metrics as M
from .common import path_image, png, reference, solve
from .config import TITLES

#: a mode's shadow contrast counts as right within this relative distance of the reference's
CONTRAST_TOL = 0.10


def spot_shadow_xml(cfg: dict, res, with_object: bool = True) -> str:
    """The scene as Mitsuba XML (``with_object=False``: the floor alone, for the mask)."""
    R = float(cfg["object_radius"])
    sphere = (f'<shape type="sphere" id="ball"><point name="center" x="0" y="{R:g}" z="0"/>'
              f'<float name="radius" value="{R:g}"/><bsdf type="diffuse"><rgb '
              f'name="reflectance" value="0.7, 0.7, 0.7"/></bsdf></shape>'
              if with_object else "")
    return f"""<scene version="3.0.0">
<integrator type="path"><integer name="max_depth" value="-1"/></integrator>
<sensor type="perspective"><float name="fov" value="38"/>
 <transform name="to_world"><lookat origin="0.6, 2.3, -2.6" target="0.25, 0.05, -0.15"
  up="0, 1, 0"/></transform>
 <sampler type="independent"><integer name="sample_count" value="16"/></sampler>
 <film type="hdrfilm"><integer name="width" value="{res[0]}"/>
  <integer name="height" value="{res[1]}"/><rfilter type="box"/></film></sensor>
<emitter type="spot" id="spot">
 <transform name="to_world"><lookat origin="-1.5, 2.0, 0.8" target="0.3, 0, -0.3"
  up="0, 1, 0"/></transform>
 <rgb name="intensity" value="{cfg['intensity']:g}, {cfg['intensity']:g}, {cfg['intensity']:g}"/>
 <float name="cutoff_angle" value="35"/><float name="beam_width" value="28"/></emitter>
<shape type="rectangle" id="floor">
 <transform name="to_world"><scale x="2.5" y="2.5"/><rotate x="1" angle="-90"/></transform>
 <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.6, 0.6"/></bsdf></shape>
{sphere}
</scene>"""


def shadow_mask(D, U, floor, fraction: float = 0.5, ring_px: int = 6) -> tuple:
    """The shadow mask and its lit ring from direct-light images.

    Parameters
    ----------
    D, U : array (h, w[, c])
        Direct light with and without the occluder.
    floor : bool array (h, w)
        Pixels on the receiving floor.
    fraction : float
        Shadow: ``D < fraction * U``.
    ring_px : int
        Ring width in pixels (lit: ``D >= 0.9 U``).

    Returns
    -------
    (shadow, ring) : bool arrays (h, w); only where ``U`` exceeds 5% of its maximum (in the
    spot's cone).
    """
    from scipy.ndimage import binary_dilation

    D, U = (np.asarray(x, np.float64) for x in (D, U))
    if D.ndim == 3:
        D, U = D.mean(-1), U.mean(-1)
    lit_cone = np.asarray(floor, bool) & (U > 0.05 * U.max())
    shadow = lit_cone & (D < fraction * U)
    near = binary_dilation(shadow, iterations=ring_px) if shadow.any() else shadow
    ring = lit_cone & near & (D >= 0.9 * U)
    return shadow, ring


def contrast(img, shadow, ring) -> float:
    """mean(img in shadow) / mean(img in ring) (channels averaged)."""
    x = np.asarray(img, np.float64)
    x = x.mean(-1) if x.ndim == 3 else x
    return float(x[shadow].mean() / max(x[ring].mean(), 1e-12))


def _masks(cfg, res, out: Path) -> tuple:
    import mitsuba as mi
    from PIL import Image

    from ...render.images import make_sensor, render_image

    def still(obj: bool, integ: dict, spp: int):
        sc = mi.load_string(spot_shadow_xml(cfg, res, obj))
        img, _ = render_image(sc, integ, make_sensor(sc, res, spp, 5), spp, 5)
        return np.asarray(img)[..., :3]

    imgs = [still(obj, {"type": "direct"}, 16) for obj in (True, False)]
    pos = still(True, {"type": "aov", "aovs": "p:position"}, 1)
    floor = np.abs(pos[..., 1]) < 1e-3 * cfg["object_radius"]
    shadow, ring = shadow_mask(imgs[0], imgs[1], floor, cfg["shadow_fraction"], cfg["ring_px"])
    vis = np.zeros(shadow.shape + (3,), np.uint8)
    vis[shadow] = (255, 255, 255)
    vis[ring] = (90, 160, 255)
    Image.fromarray(vis).save(out / "mask.png")
    return shadow, ring


def _measure(img, ref, shadow, ring) -> dict:
    mm = M.masked_metrics(img, ref["image"], shadow, ref["variance"])
    whole = M.masked_metrics(img, ref["image"], np.ones(shadow.shape, bool), ref["variance"])
    return {"relmse_mask": mm["relmse_vs_truth"], "relmse": whole["relmse_vs_truth"],
            "brightness_mask": mm["brightness_ratio"], "contrast": contrast(img, shadow, ring)}


def _hybrid(model, sol, res, mode: str, cfg: dict) -> tuple:
    """One warm hybrid render of ``mode``: (image, render seconds, settings)."""
    from ...render import images as R
    from ...render.denoise import denoise_still, denoiser_available
    from ...solution.binding import substitute

    if mode == "radiosity":
        direct, gather, spp, dn = "radiosity", 0, cfg["spp"], False
    else:
        direct, gather, spp = R.DEFAULT_DIRECT, R.auto_gather(sol), R.DEFAULT_SPP
        dn = denoiser_available()
    scene = substitute(model, sol)
    integ = R.integrator_dict("discrad", direct=direct, gather=gather,
                              gather_min_distance=R.gather_cutoff(sol) if gather else None)
    R.render_image(scene, integ, R.make_sensor(model.mi_scene, res, 1, 3), 1, 3)  # compile
    sensor = R.make_sensor(model.mi_scene, res, spp, 7)
    img, secs = R.render_image(scene, integ, sensor, spp, 7)
    if dn:
        d = denoise_still(scene, sensor, img, spp, 7)
        img, secs = d["image"], secs + d["seconds"]["aovs"] + d["seconds"]["denoise"]
    return img, secs, {"direct": direct, "gather": gather, "spp": spp, "denoise": dn}


def compute_spot_shadow(out: Path, cfg: dict, base: dict) -> dict:
    from ... import load_scene
    from ...display import meshes as display
    from ...solution.format import Solution

    res = tuple(base["res"])
    xml = out / "spot-shadow.xml"
    xml.write_text(spot_shadow_xml(cfg, res))
    model = load_scene(str(xml))
    ref = reference(model, res, cfg.get("ref_spp", base["ref_spp"]))
    shadow, ring = _masks(cfg, res, out)
    pimg, psecs = path_image(model, res, cfg["path_spp"], seed=21)
    data = {"reference_contrast": contrast(ref["image"], shadow, ring),
            "mask_pixels": int(shadow.sum()), "ring_pixels": int(ring.sum()),
            "reference_noise_mask": -M.masked_metrics(ref["image"], ref["image"], shadow,
                                                      ref["variance"])["relmse_vs_truth"],
            "path": {"spp": cfg["path_spp"], "seconds": psecs,
                     **_measure(pimg, ref, shadow, ring)},
            "rows": [], "modes": ["radiosity", "defaults"]}
    png(ref["image"], out / "reference.png")
    png(pimg, out / f"path-{cfg['path_spp']}.png")
    for r in cfg["resolutions"]:
        t0 = time.perf_counter()
        result = solve(model, resolution=r)
        mp = display.MeshParams()
        sol = Solution.from_result(result, display.display_meshes(result, mp), mp)
        row = {"resolution": r, "solve_seconds": time.perf_counter() - t0}
        for mode in data["modes"]:
            img, secs, how = _hybrid(model, sol, res, mode, cfg)
            row[mode] = {"render_seconds": secs, **how, **_measure(img, ref, shadow, ring)}
            png(img, out / f"{mode}-r{r}.png")
        data["rows"].append(row)
    xml.unlink()
    return data


def plot_spot_shadow(d: dict, out: Path) -> list[str]:
    plt = charts.pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=110)
    rs = [row["resolution"] for row in d["rows"]]
    for i, mode in enumerate(d["modes"]):
        ax.plot(rs, [max(row[mode]["relmse_mask"], 1e-9) for row in d["rows"]], "-o",
                color=f"C{i}", ms=4, label=f"discrad, {mode}")
    ax.axhline(max(d["path"]["relmse_mask"], 1e-9), color="k", ls="--", lw=1,
               label=f"path {d['path']['spp']} spp")
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xticks(rs, [str(r) for r in rs])
    ax.set_xlabel("solve resolution (voxels along the longest side)")
    ax.set_ylabel("relMSE in the shadow mask (reference noise removed)")
    ax.set_title(TITLES["spot-shadow"], fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "spot_shadow.png")
    plt.close(fig)
    files = [str(out / "spot_shadow.png")]
    stills = [(out / "reference.png", "reference (path)"), (out / "mask.png",
                                                            "shadow mask (white), ring (blue)")]
    for mode in d["modes"]:
        for r in (rs[0], rs[-1]):
            stills.append((out / f"{mode}-r{r}.png", f"{mode}, r{r}"))
    if all(p.exists() for p, _ in stills):
        files.append(charts.image_grid([(str(p), t) for p, t in stills],
                                       out / "spot_shadow_stills.png", ncols=3))
    return files


def first_within(d: dict, mode: str, tol: float = CONTRAST_TOL):
    """The lowest resolution from which on ``mode``'s contrast stays within ``tol``
    (relative) of the reference's; None if never."""
    c0 = d["reference_contrast"]
    ok = [abs(row[mode]["contrast"] / c0 - 1) <= tol for row in d["rows"]]
    for i in range(len(ok)):
        if all(ok[i:]):
            return d["rows"][i]["resolution"]
    return None


def verdict_spot_shadow(d: dict) -> str:
    c0 = d["reference_contrast"]
    parts = [f"Reference shadow contrast (mean in the mask / mean of the lit ring around it) "
             f"{c0:.3f} over {d['mask_pixels']} mask pixels; path {d['path']['spp']} spp: "
             f"{d['path']['contrast']:.3f}, relMSE in the mask "
             f"{d['path']['relmse_mask']:.2e}."]
    for mode in d["modes"]:
        r = first_within(d, mode)
        cs = ", ".join(f"r{row['resolution']} {row[mode]['contrast']:.3f}" for row in d["rows"])
        lo, hi = d["rows"][0][mode], d["rows"][-1][mode]
        when = (f"within {100 * CONTRAST_TOL:.0f}% of the reference's from resolution {r} on"
                if r is not None else f"never within {100 * CONTRAST_TOL:.0f}% of the "
                "reference's up to resolution " + str(d["rows"][-1]["resolution"]))
        off = hi["contrast"] / c0 - 1
        parts.append(f"{mode}: contrast {cs}: {when} ({100 * off:+.0f}% at "
                     f"r{d['rows'][-1]['resolution']}); relMSE in the mask "
                     f"{lo['relmse_mask']:.2e} (r{d['rows'][0]['resolution']}) -> "
                     f"{hi['relmse_mask']:.2e} (r{d['rows'][-1]['resolution']}).")
    return " ".join(parts)
