"""Blotches: the low-frequency error of the hybrid, per render mode, as the *blurred* relMSE.

Issue 13: on the room (a small lamp inside a shade) the hybrid's walls show blotches (the ray
effect of the shade's bright inside, seen through its openings along the discrete directions).
Plain relMSE is dominated by a path tracer's pixel noise; after a Gaussian blur of both images
(sigma ``BLUR_SIGMA`` = 3 px, per channel, :func:`blur`) the noise averages out and the
low-frequency error stays:

    blurred relMSE = mean((G * x - G * ref)^2 / ((G * ref)^2 + eps)),  eps = 0.01

(:func:`blurred_relmse`).  The reference's own noise after the blur (:func:`blurred_noise`) is
``mean(G' * var / (4 pi sigma^2) / ((G * ref)^2 + eps))``, ``G'`` the Gaussian of sigma
``sigma / sqrt(2)`` (``sum g^2 = G'`` normalised by ``1 / (4 pi sigma^2)`` for a 2D Gaussian).

Compute step: one default solve (``solve_scene(model, Params())`` + ``display_meshes(result,
MeshParams())``, as ``discrad solve``), then the hybrid in the modes of :data:`MODES` (the
defaults: ``discrad render``'s, :data:`~mitsuba_discrad.render.images.DEFAULT_DIRECT` /
``DEFAULT_GATHER`` / ``DEFAULT_SPP``, denoised when ``pyoidn`` is installed), and Mitsuba's
``path`` and path + OIDN at ``path_spp`` as peers.  Per run: relMSE (raw and less the
reference's noise), blurred relMSE, brightness (mean / reference mean) and render seconds
(warm: a 1-spp render first compiles the kernels; denoise time, AOVs included, counted).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .. import charts
from .. import metrics as M
from .common import png, reference
from .config import TITLES

#: the blur's standard deviation, pixels
BLUR_SIGMA = 3.0
#: the blurred error maps' colour scale: |G x - G ref| / (G ref + sqrt(eps)) clipped here
MAP_VMAX = 0.25
SEED = 1000
#: the hybrid's modes: (label, direct, gather, denoise); ``None``: the defaults of
#: ``discrad render`` (filled in by :func:`modes`), spp the config's (``None``: DEFAULT_SPP)
MODES = (("radiosity g0", "radiosity", 0, False), ("render g0", "render", 0, False),
         ("defaults", None, None, None), ("render g4", "render", 4, False))


def blur(img, sigma: float = BLUR_SIGMA) -> np.ndarray:
    """A Gaussian blur of sigma ``sigma`` px over the image plane, per channel (float64)."""
    from scipy.ndimage import gaussian_filter

    x = np.nan_to_num(np.asarray(img, np.float64)[..., :3])
    return gaussian_filter(x, sigma=(sigma, sigma, 0))


def blurred_relmse(img, ref, sigma: float = BLUR_SIGMA) -> float:
    """relMSE of the two blurred images (:func:`blur`; ``eps`` of :mod:`..metrics`)."""
    return M.relmse(blur(img, sigma), blur(ref, sigma))


def blurred_noise(ref, var, sigma: float = BLUR_SIGMA) -> float:
    """The reference's own share of :func:`blurred_relmse` (its blurred variance of the mean)."""
    from scipy.ndimage import gaussian_filter

    v = gaussian_filter(np.asarray(var, np.float64)[..., :3],
                        sigma=(sigma / np.sqrt(2), sigma / np.sqrt(2), 0))
    v /= 4 * np.pi * sigma * sigma
    b = blur(ref, sigma)
    return float(np.mean(v / (b * b + M.EPS)))


def blurred_error_map(img, ref, sigma: float = BLUR_SIGMA) -> np.ndarray:
    """``|G x - G ref| / (G ref + sqrt(eps))`` per pixel, mean over channels, ``(h, w)``."""
    return M.relative_error_map(blur(img, sigma), blur(ref, sigma))


def modes(spp: int | None = None) -> list[dict]:
    """:data:`MODES` with ``discrad render``'s defaults filled in."""
    from ...render import images as R
    from ...render.denoise import denoiser_available

    out = []
    for label, direct, gather, dn in MODES:
        if direct is None:
            direct, gather, dn = R.DEFAULT_DIRECT, R.GATHER_AUTO, bool(denoiser_available())
            label = f"defaults ({direct} g{gather}{', OIDN' if dn else ''})"
        out.append({"label": label, "direct": direct, "gather": gather, "denoise": dn,
                    "spp": int(spp or R.DEFAULT_SPP), "default": label.startswith("defaults")})
    return out


def _metrics(img, ref: dict) -> dict:
    rel = M.relmse(img, ref["image"])
    return {"relmse": rel, "relmse_vs_truth": rel - ref["noise"],
            "blurred_relmse": M.relmse(blur(img), ref["blurred"]),
            "brightness": M.brightness_ratio(img, ref["image"])}


def _render(model, scene, integ, res, spp, dn) -> tuple:
    """A warm render (1-spp compile first), optionally denoised: ``(image, seconds)``."""
    from ...render import images as R
    from ...render.denoise import denoise_still

    warm = R.make_sensor(model.mi_scene, tuple(res), 1, SEED + 7)
    img, _ = R.render_image(scene, integ, warm, 1, SEED + 7)
    if dn:
        denoise_still(scene, warm, img, 1, SEED + 7)
    sensor = R.make_sensor(model.mi_scene, tuple(res), spp, SEED)
    img, secs = R.render_image(scene, integ, sensor, spp, SEED)
    if dn:
        d = denoise_still(scene, sensor, img, spp, SEED)
        img, secs = d["image"], secs + d["seconds"]["aovs"] + d["seconds"]["denoise"]
    return img, secs


def _solve(model) -> tuple:
    from ...display.meshes import MeshParams, display_meshes
    from ...solution.format import Solution
    from ...solve.pipeline import Params, solve_scene

    t0 = time.perf_counter()
    result = solve_scene(model, Params())
    meshes = display_meshes(result, MeshParams())
    sol = Solution.from_result(result, meshes, MeshParams())
    return sol, time.perf_counter() - t0, result.summary()


def _still(out: Path, tag: str, img, ref: dict) -> None:
    from PIL import Image

    png(img, out / f"{tag}.png")
    err = blurred_error_map(img, ref["image"])
    Image.fromarray(M.error_map_rgb(err, MAP_VMAX)).save(out / f"{tag}-blurred-error.png")


def compute_blotches(out: Path, cfg: dict, base: dict) -> dict:
    from ... import load_scene
    from ...render import images as R
    from ...solution.binding import substitute

    res = tuple(cfg.get("res") or base["res"])
    model = load_scene(cfg["scene"])
    r = reference(model, res, cfg["ref_spp"])
    ref = {"image": r["image"], "noise": M.reference_noise(r["image"], r["variance"]),
           "blurred": blur(r["image"]),
           "blurred_noise": blurred_noise(r["image"], r["variance"])}
    png(r["image"], out / "reference.png")
    sol, solve_s, summary = _solve(model)
    scene = substitute(model, sol)
    runs = []
    for m in modes(cfg.get("spp")):
        m["gather"] = int(R.resolve_gather(m["gather"], sol))
        if m["default"]:
            m["label"] = m["label"].replace(f"g{R.GATHER_AUTO}", f"g{m['gather']}")
        if m["direct"] == "render" or m["gather"]:
            R.check_indirect(sol, "direct" if m["direct"] == "render" else "gather")
        integ = R.integrator_dict("discrad", direct=m["direct"], gather=m["gather"],
                                  gather_min_distance=R.gather_cutoff(sol) if m["gather"]
                                  else None)
        img, secs = _render(model, scene, integ, res, m["spp"], m["denoise"])
        runs.append({**m, "kind": "hybrid", "seconds": secs, **_metrics(img, ref)})
        if m["default"]:
            _still(out, "defaults", img, ref)
    path = R.integrator_dict("path")
    for label, dn in (("path", False), ("path + OIDN", True)):
        img, secs = _render(model, model.mi_scene, path, res, cfg["path_spp"], dn)
        runs.append({"label": f"{label} {cfg['path_spp']} spp", "kind": "peer", "denoise": dn,
                     "spp": cfg["path_spp"], "seconds": secs, **_metrics(img, ref)})
        _still(out, "path-oidn" if dn else "path", img, ref)
    return {"scene": cfg["scene"], "res_used": list(res), "solve_seconds": solve_s,
            "elements": summary.get("elements"), "sigma": BLUR_SIGMA, "map_vmax": MAP_VMAX,
            "reference": {"spp": cfg["ref_spp"], "relmse_noise": ref["noise"],
                          "blurred_relmse_noise": ref["blurred_noise"],
                          "cached": bool(r["cached"])},
            "runs": runs}


def _pick(d: dict) -> tuple:
    """``(defaults, path, path + OIDN)`` runs."""
    dflt = next(r for r in d["runs"] if r.get("default"))
    peers = [r for r in d["runs"] if r["kind"] == "peer"]
    path = next(r for r in peers if not r["denoise"])
    oidn = next(r for r in peers if r["denoise"])
    return dflt, path, oidn


def plot_blotches(d: dict, out: Path) -> list[str]:
    plt = charts.pyplot()
    runs = d["runs"]
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=110)
    x = np.arange(len(runs))
    colors = ["C3" if r.get("default") else ("C0" if r["kind"] == "hybrid" else "C7")
              for r in runs]
    vals = [max(r["blurred_relmse"], 1e-12) for r in runs]
    ax.bar(x, vals, color=colors)
    for i, r in enumerate(runs):
        ax.text(i, vals[i], f"{vals[i]:.2e}\n{r['seconds']:.2f} s", ha="center", va="bottom",
                fontsize=6)
    noise = d["reference"]["blurred_relmse_noise"]
    ax.axhline(max(noise, 1e-12), color="k", ls=":", lw=1,
               label=f"reference's own blurred noise {noise:.1e}")
    ax.set_xticks(x, [r["label"] for r in runs], rotation=20, ha="right", fontsize=7)
    ax.set_yscale("log")
    ax.set_ylim(top=max(vals) * 4)
    ax.set_ylabel(f"blurred relMSE (Gaussian sigma {d['sigma']:g} px)")
    ax.set_title(f"{TITLES['blotches']} ({d['scene']}, {d['res_used'][0]}x"
                 f"{d['res_used'][1]})", fontsize=8)
    ax.legend(fontsize=7)
    ax.grid(True, axis="y", which="both", alpha=0.25)
    fig.tight_layout()
    fig.savefig(out / "blotches.png")
    plt.close(fig)
    files = [str(out / "blotches.png")]
    if (out / "defaults.png").is_file():
        v = d["map_vmax"]
        panels = [(str(out / "reference.png"), f"reference {d['reference']['spp']} spp"),
                  (str(out / "defaults.png"), "hybrid, defaults"),
                  (str(out / "path.png"), "path"), (str(out / "path-oidn.png"), "path + OIDN"),
                  ("", ""),
                  (str(out / "defaults-blurred-error.png"), f"defaults: blurred error (0-{v:g})"),
                  (str(out / "path-blurred-error.png"), f"path: blurred error (0-{v:g})"),
                  (str(out / "path-oidn-blurred-error.png"),
                   f"path + OIDN: blurred error (0-{v:g})")]
        files.append(charts.image_grid(panels, out / "blotches_stills.png", ncols=4))
    return files


def verdict_blotches(d: dict) -> str:
    dflt, path, oidn = _pick(d)
    b = max(dflt["blurred_relmse"], 1e-12)
    rp, ro = path["blurred_relmse"] / b, oidn["blurred_relmse"] / b
    ref = d["reference"]
    best = min((r for r in d["runs"] if r["kind"] == "hybrid"), key=lambda r: r["blurred_relmse"])
    goal = "meets" if rp >= 2 else "misses"
    return (f"On the {d['scene']} at {d['res_used'][0]}x{d['res_used'][1]}, {dflt['label']} "
            f"({dflt['spp']} spp, {dflt['seconds']:.2f} s render after a {d['solve_seconds']:.1f}"
            f" s solve) has blurred relMSE {dflt['blurred_relmse']:.2e} (relMSE "
            f"{dflt['relmse_vs_truth']:.2e}, brightness {dflt['brightness']:.3f}) against "
            f"{path['label']}'s {path['blurred_relmse']:.2e} ({path['seconds']:.2f} s) and "
            f"{oidn['label']}'s {oidn['blurred_relmse']:.2e} ({oidn['seconds']:.2f} s): "
            f"ratio path / hybrid {rp:.2f}, path + OIDN / hybrid {ro:.2f} (issue 13 asks >= 2 "
            f"against path: this {goal} it; the peers are at {path['spp']} spp, not at equal "
            f"time). The lowest blurred relMSE among the hybrid's modes is {best['label']}'s "
            f"{best['blurred_relmse']:.2e}. Reference: path {ref['spp']} spp, its own noise "
            f"{ref['relmse_noise']:.1e} in relMSE (subtracted) and "
            f"{ref['blurred_relmse_noise']:.1e} after the blur (not subtracted).")
