"""The demo: discrad against Mitsuba's path tracer on the bundled Cornell box (``discrad demo``).

One run computes, in this order:

* the radiosity solve and its display meshes, written as a solution directory (``solution/``);
* the hybrid image (``discrad`` integrator) rendered with that solution (``hybrid.exr``);
* a path-traced reference image (Mitsuba ``path``, unbounded depth; ``path_reference.exr``);
* a path-traced image given the hybrid's whole time, solve + meshes + render, as its sample
  budget (``path_equal_time.exr``: ``spp = discrad seconds / reference seconds per spp``);
  every side is timed warm, as path's equal-time render is (its kernels compiled by the
  reference render): the solve after an untimed one at :data:`WARMUP_RESOLUTION`, which
  compiles the solver's kernels on a fresh checkout (numba's, cached on disk afterwards: in a
  fresh clone the timed solve had taken ~20 s of compilation and path at "equal time" got
  3036 spp, relMSE 2.30e-4 against the hybrid's 2.45e-4; warm it gets about 300);
* a side-by-side still: hybrid, path at equal time, reference (``side_by_side.png``);
* per shape, discrad's area-mean outgoing radiance next to a path-traced estimate of it
  (:func:`.references.shape_radiance`) and the relative error ``(discrad - path) / path``;

and writes it all to ``demo.json``.  The image errors are :func:`.metrics.relmse` against the
reference, and the brightness ratio ``mean(hybrid) / mean(reference)``.

``progress`` is the pipeline's progress object (``stage(name, total)``, ``advance(n)``), or None.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..files import write_json
from .metrics import relmse

SCENE = "cornell-box"
#: resolution of the untimed solve that compiles the solver's kernels (:func:`solve_demo`)
WARMUP_RESOLUTION = 8


class _Silent:
    """A progress object that shows nothing."""

    def stage(self, name: str, total: int) -> None:
        pass

    def advance(self, n: int = 1, **info) -> None:
        pass


def solve_demo(sol_dir, resolution: int | None = None, progress=None):
    """Solve the Cornell box with the default parameters (``resolution`` if given), build the
    display meshes (their time in ``result.seconds["meshes"]``) and write the solution; first,
    untimed, the same at :data:`WARMUP_RESOLUTION` (the kernels' compilation, module docstring).

    Returns the :class:`~mitsuba_discrad.solve.pipeline.Result` and the in-memory
    :class:`~mitsuba_discrad.solution.format.Solution` (the renders bind it without reading
    the files back).
    """
    from ..display.meshes import MeshParams, display_meshes
    from ..solution.format import Solution
    from ..solve import pipeline

    params = pipeline.Params()
    if resolution:
        params.resolution = resolution
    prog = progress or _Silent()
    mesh_params = MeshParams()
    prog.stage("warm-up solve (compiles the kernels on first use)", 1)
    warm = pipeline.solve_scene(SCENE, replace(params, resolution=WARMUP_RESOLUTION))
    display_meshes(warm, mesh_params)
    prog.advance(1)
    result = pipeline.solve_scene(SCENE, params, progress=progress)
    t0 = time.perf_counter()
    n = sum(1 for s in result.scene.shapes if s.material != "none")
    prog.stage(f"display meshes ({mesh_params.mesh})", n)
    meshes = display_meshes(result, mesh_params, progress=lambda sid: prog.advance(1))
    sol = Solution.from_result(result, meshes, mesh_params)
    result.seconds["meshes"] = time.perf_counter() - t0
    sol.write(sol_dir)
    return result, sol


def render_hybrid(model, sol, spp: int, size, progress=None) -> dict:
    """The hybrid image of the solution with ``discrad render``'s defaults (direct light per
    pixel, the final gather, denoised when pyoidn is installed; after a 16x16 warm-up render
    that pays the JIT); :func:`~mitsuba_discrad.render.images.render_solution`'s dict, its
    ``seconds["render"]`` including the AOVs and the denoiser."""
    from ..render import images as R
    from ..render.denoise import denoise_still, denoiser_available

    prog = progress or _Silent()
    prog.stage("hybrid render", 1)
    kw = {"direct": R.DEFAULT_DIRECT, "gather": R.GATHER_AUTO}
    R.render_solution(model, sol, "discrad", 1, (16, 16), **kw)  # JIT warm-up
    hyb = R.render_solution(model, sol, "discrad", spp, size, **kw)
    if denoiser_available():
        sensor = R.make_sensor(model.mi_scene, size, spp, 0)
        denoise_still(hyb["scene"], R.make_sensor(model.mi_scene, (16, 16), 1, 0),
                      hyb["image"][:16, :16], 1, 0)  # warm-up (AOV kernel, OIDN)
        d = denoise_still(hyb["scene"], sensor, hyb["image"], spp, 0)
        hyb["image"] = d["image"]
        hyb["seconds"]["render"] += d["seconds"]["aovs"] + d["seconds"]["denoise"]
    prog.advance(1)
    return hyb


def path_image(model, size, spp: int, seed: int) -> tuple[np.ndarray, float]:
    """A Mitsuba ``path`` image (unbounded depth): (image, render seconds)."""
    from ..render import images as R

    sensor = R.make_sensor(model.mi_scene, size, spp, seed=seed)
    return R.render_image(model.mi_scene, R.integrator_dict("path"), sensor, spp, seed=seed)


def render_reference(model, size, spp: int, progress=None) -> tuple[np.ndarray, float]:
    """The path-traced reference image (seed 1): (image, seconds)."""
    prog = progress or _Silent()
    prog.stage("path-traced reference image", 1)
    out = path_image(model, size, spp, seed=1)
    prog.advance(1)
    return out


def equal_time_spp(discrad_seconds: float, ref_seconds: float, ref_spp: int) -> int:
    """Samples per pixel the path tracer renders in ``discrad_seconds`` (at least 1), at the
    reference's measured speed."""
    return max(1, int(discrad_seconds / (ref_seconds / ref_spp)))


def render_equal_time(model, size, spp: int, progress=None) -> tuple[np.ndarray, float]:
    """The path tracer at ``spp`` (:func:`equal_time_spp`; seed 2): (image, seconds)."""
    prog = progress or _Silent()
    prog.stage(f"path tracer at equal time ({spp} spp)", 1)
    out = path_image(model, size, spp, seed=2)
    prog.advance(1)
    return out


def shape_reference(model, samples: int, progress=None) -> dict:
    """Per-shape path-traced mean radiance, :func:`.references.shape_radiance`."""
    from .references import shape_radiance

    prog = progress or _Silent()
    prog.stage("per-shape path-traced reference", 1)
    ref = shape_radiance(model.mi_scene, samples)
    prog.advance(1)
    return ref


def side_by_side(pngs: list, out_png) -> Path:
    """The PNG stills pasted left to right into ``out_png``."""
    from PIL import Image

    stills = [Image.open(p) for p in pngs]
    side = Image.new("RGB", (sum(im.width for im in stills), stills[0].height))
    for k, im in enumerate(stills):
        side.paste(im, (k * im.width, 0))
    side.save(out_png)
    return Path(out_png)


def shape_table(result, ref: dict) -> list[dict]:
    """Per shape: discrad's and the path tracer's mean radiance (R, G, B), the latter's standard
    error, and the relative error ``(discrad - path) / path`` per channel."""
    rows = []
    for s in result.shape_means():
        r = ref[s["id"]]
        got, want = np.asarray(s["mean_radiance"]), r["mean"]
        rel = (got - want) / np.maximum(want, 1e-12)
        rows.append({"id": s["id"], "discrad": got.tolist(), "path": want.tolist(),
                     "path_stderr": r["stderr"].tolist(), "relative_error": rel.tolist()})
    return rows


def run_demo(out_dir, *, resolution: int | None = None, size=(256, 256), spp: int = 128,
             reference_spp: int = 1024, reference_samples: int = 1 << 18,
             progress=None) -> dict:
    """The whole demo into ``out_dir``; returns what ``demo.json`` holds.

    Parameters
    ----------
    out_dir : str or Path
    resolution : int, optional
        Voxel resolution (default: the solver's).
    size : (int, int)
        Image width and height.
    spp, reference_spp : int
        Samples per pixel of the hybrid image and of the path-traced reference.
    reference_samples : int
        Path-traced samples per shape for the per-shape reference.
    progress : optional
        The pipeline's progress object.

    Returns
    -------
    dict
        ``solve`` (the solve's summary), ``comparison`` (:func:`shape_table`), ``images``
        (sizes, spp, times, relMSEs, brightness ratio), ``files`` and ``output``.
    """
    from ..render.images import write_images

    out = Path(out_dir)
    result, sol = solve_demo(out / "solution", resolution, progress)
    model = result.scene
    hyb = render_hybrid(model, sol, spp, size, progress)
    ref_img, ref_secs = render_reference(model, size, reference_spp, progress)
    discrad_secs = result.seconds["total"] + result.seconds["meshes"] + hyb["seconds"]["render"]
    eq_spp = equal_time_spp(discrad_secs, ref_secs, reference_spp)
    eq_img, eq_secs = render_equal_time(model, size, eq_spp, progress)
    ref = shape_reference(model, reference_samples, progress)

    files = {"hybrid": write_images(hyb["image"], out / "hybrid.exr"),
             "reference": write_images(ref_img, out / "path_reference.exr"),
             "path_equal_time": write_images(eq_img, out / "path_equal_time.exr")}
    side_by_side([files[k]["png"] for k in ("hybrid", "path_equal_time", "reference")],
                 out / "side_by_side.png")
    images = {
        "resolution": list(size), "hybrid_spp": spp, "reference_spp": reference_spp,
        "discrad_seconds": discrad_secs, "hybrid_render_seconds": hyb["seconds"]["render"],
        "path_equal_time_spp": eq_spp, "path_equal_time_seconds": eq_secs,
        "brightness_ratio_hybrid": float(hyb["image"].mean() / ref_img.mean()),
        "relmse_hybrid": relmse(hyb["image"], ref_img),
        "relmse_path_equal_time": relmse(eq_img, ref_img),
    }
    info = {"solve": result.summary(), "comparison": shape_table(result, ref), "images": images,
            "files": files, "output": str(out)}
    write_json(info, out / "demo.json")
    return info
