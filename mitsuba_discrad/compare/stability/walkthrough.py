r"""Walkthrough: one solve, N views (a figure, not a failure mode).

The radiosity solution is view independent, so a walkthrough of ``N`` views costs discrad one
solve and ``N`` renders, where a path tracer (plain or denoised) pays every frame in full.  The
figure measures both on one camera path through the scene, for ``N`` in ``cfg["frames"]``:

* the camera path (:func:`walk_poses`): the scene's first camera swung about the vertical axis
  through the centre of the bounding box by ``degrees`` in all (from ``-degrees / 2`` to
  ``+degrees / 2``, the camera keeping its own viewing direction relative to the swing) while
  it moves towards the centre by up to ``dolly`` of its distance (``1 - dolly sin(pi s)`` along
  the path, ``s`` in [0, 1]: in, then out again); ``N`` views are ``N`` evenly spread values of
  ``s`` (``N = 1``: the middle).  A short dolly and pan in front of the camera, not a full
  orbit: a closed room (a Cornell box) seen from all round is seen from behind its walls;
* discrad: ONE default solve (``solve_scene(model, Params())``, display meshes with
  ``MeshParams()``, the in-memory solution; kernels compiled by an untimed tiny solve first),
  timed; every frame rendered by the hybrid with ``discrad flythrough``'s defaults at the time
  of the run (:func:`walk_defaults`; ``cfg["hybrid"]`` may say ``"render-defaults"``, those of
  ``discrad render`` for a still, :func:`render_defaults`, or name spp, ``direct``, ``gather``,
  ``denoise``; a test keeps :func:`render_defaults` equal to the command's), timed
  warm (one untimed 1-spp render compiles the kernels); ``total(N) = solve + sum of the N
  frames``;
* path and path + OIDN (``path`` at ``spp``, albedo and normal AOVs, OIDN; all timed) on a spp
  ladder (``cfg["path_spp"]``) on each of the reference views: ``total(N, spp) = N x`` the mean
  per-frame time at that spp;
* references (Mitsuba's ``path``, ``cfg["ref_spp"]`` spp in 16 seeded passes, cached under the
  references' cache with the view in the key) only for ``cfg["ref_views"]`` views evenly spread
  along the same path (``s = j / (k - 1)``); every method's relMSE (less the reference's own
  noise) is the mean over those ``k`` views: the estimate of the mean relMSE of a frame of the
  path, whatever ``N`` (the views of a given ``N`` are not all referenced);
* equal time: at discrad's ``total(N)``, each peer's mean relMSE interpolated on its ``total(N,
  spp)`` curve (log-log, :func:`..sweep.interp_loglog`; outside the ladder a power law, flagged
  ``extrapolated``) and the ratios ``peer / discrad`` (> 1: discrad better).
"""

from __future__ import annotations

import hashlib
import os
import time
from pathlib import Path

import numpy as np

PEERS = ("path", "path-oidn")
#: seeds: discrad frames, path ladder, references (pass k: REF_SEED + k)
SEED, PATH_SEED, REF_SEED, REF_PASSES = 7, 1000, 0, 16


def render_defaults() -> dict:
    """``discrad render``'s hybrid defaults: spp, ``direct``, ``gather``
    (:data:`~mitsuba_discrad.render.images.DEFAULT_SPP`, ...) and ``denoise`` (on when
    ``pyoidn`` is installed)."""
    from ...render import images as R
    from ...render.denoise import denoiser_available

    return {"spp": R.DEFAULT_SPP, "direct": R.DEFAULT_DIRECT, "gather": R.GATHER_AUTO,
            "denoise": bool(denoiser_available())}


def walk_defaults() -> dict:
    """``discrad flythrough``'s hybrid defaults (the walkthrough's own: one solve, many frames):
    spp, ``direct``, ``gather`` (:data:`~mitsuba_discrad.render.images.WALK_SPP`, ...), no
    per-frame denoiser."""
    from ...render import images as R

    return {"spp": R.WALK_SPP, "direct": R.WALK_DIRECT, "gather": R.WALK_GATHER,
            "denoise": False}


def walk_poses(to_world, centre, frames: int, degrees: float = 24.0, dolly: float = 0.25,
               axis: str = "up") -> list[np.ndarray]:
    """``frames`` camera matrices (4x4, without the camera's own scale) along the walk.

    View ``i`` has ``s = i / (frames - 1)`` (0.5 for one frame): the camera's offset from
    ``centre`` is turned by ``degrees (s - 1/2)`` about the axis
    (:func:`~mitsuba_discrad.render.flythrough.orbit_axis`) and scaled by ``1 - dolly sin(pi
    s)``; its viewing direction and up vector turn with it.  A camera at the centre only turns.

    Raises
    ------
    ParameterError
        ``frames < 1`` or ``dolly`` outside [0, 1).
    """
    from ...errors import ParameterError
    from ...render.flythrough import camera_frame, look_at, orbit_axis, rotation

    if frames < 1:
        raise ParameterError("frames", frames, f"must be >= 1, got {frames}")
    if not 0.0 <= dolly < 1.0:
        raise ParameterError("dolly", dolly, f"must be in [0, 1), got {dolly}")
    cam = camera_frame(to_world)
    c = np.asarray(centre, dtype=np.float64)
    k = orbit_axis(to_world, axis)
    offset = cam["origin"] - c
    poses = []
    for i in range(frames):
        s = i / (frames - 1) if frames > 1 else 0.5
        R = rotation(k, np.radians(degrees) * (s - 0.5))
        o = c + (R @ offset) * (1.0 - dolly * np.sin(np.pi * s))
        poses.append(look_at(o, o + R @ cam["forward"], R @ cam["up"]))
    return poses


def camera_path(model, frames: int, cfg: dict) -> list[np.ndarray]:
    """The walk's ``to_world`` matrices for the scene's first sensor (its scale kept)."""
    from ...render.flythrough import camera_scale

    sensor = model.mi_scene.sensors()[0]
    M = np.array(sensor.world_transform().matrix, dtype=np.float64).reshape(4, 4)
    scale = camera_scale(M)
    return [P @ scale for P in walk_poses(M, model.bbox.mean(0), frames, cfg["degrees"],
                                          cfg["dolly"])]


def view_reference(model, to_world, res, spp: int, passes: int = REF_PASSES) -> dict:
    """The path-traced reference of one view (cached as :mod:`..references` caches the scene's
    own camera, the view's matrix in the key): ``{"image", "variance", "noise", "cached"}``."""
    from ...files import write_exr, write_json
    from ...render import images as R
    from ..metrics import reference_noise
    from ..references import read_cached, reference_files, reference_key

    res = (int(res[0]), int(res[1]))
    base = reference_key(model, spp, res, passes, REF_SEED)
    view = np.round(np.asarray(to_world, np.float64), 9).tobytes()
    key = hashlib.sha256(base.encode() + b"|walkthrough|" + view).hexdigest()[:32]
    files = reference_files(key)
    hit = read_cached(files, res)
    if hit is None:
        per = spp // passes
        sensor = R.make_sensor(model.mi_scene, res, per, REF_SEED, to_world=to_world)
        integ = R.integrator_dict("path")
        imgs = [R.render_image(model.mi_scene, integ, sensor, per, REF_SEED + p)[0]
                .astype(np.float64) for p in range(passes)]
        mean = np.mean(imgs, axis=0)
        var = np.var(imgs, axis=0, ddof=1) / passes
        hit = {"image": mean.astype(np.float32), "variance": var.astype(np.float32)}
        files["exr"].parent.mkdir(parents=True, exist_ok=True)
        write_exr(hit["image"], files["exr"])
        write_exr(hit["variance"], files["var"])
        write_json({"scene": model.source, "spp": spp, "res": list(res), "passes": passes,
                    "to_world": np.asarray(to_world).tolist(), "key": key}, files["json"])
        cached = False
    else:
        cached = True
    return {"image": hit["image"], "variance": hit["variance"], "cached": cached,
            "noise": reference_noise(hit["image"], hit["variance"])}


def _solve(model) -> tuple:
    """The default solve, display meshes and in-memory solution, timed warm."""
    from ...display.meshes import MeshParams, display_meshes
    from ...solution.format import Solution
    from ...solve.pipeline import Params, solve_scene
    from ..methods import warm_up

    warm_up(model, "discrad", (16, 16), ("walkthrough", "discrad"))
    t0 = time.perf_counter()
    result = solve_scene(model, Params())
    meshes = display_meshes(result, MeshParams())
    sol = Solution.from_result(result, meshes, MeshParams())
    return sol, time.perf_counter() - t0, result.summary()


def _hybrid(model, sol, h: dict) -> tuple:
    """The substituted scene and a ``frame(to_world, res) -> (image, seconds)`` of the hybrid
    at ``h``'s settings (denoised when ``h["denoise"]``), compiled once."""
    from ...render import images as R
    from ...render.denoise import denoise_still
    from ...solution.binding import substitute

    gather = int(R.resolve_gather(h["gather"], sol))
    if h["direct"] == "render" or gather:
        R.check_indirect(sol, "direct" if h["direct"] == "render" else "gather")
    integ = R.integrator_dict("discrad", direct=h["direct"], gather=gather,
                              gather_min_distance=R.gather_cutoff(sol) if gather else None)
    t0 = time.perf_counter()
    scene = substitute(model, sol)
    load = time.perf_counter() - t0
    spp = int(h["spp"])

    def frame(M, res, seed=SEED):
        sensor = R.make_sensor(model.mi_scene, res, spp, seed, to_world=M)
        img, secs = R.render_image(scene, integ, sensor, spp, seed)
        if h["denoise"]:
            d = denoise_still(scene, sensor, img, spp, seed)
            img, secs = d["image"], secs + d["seconds"]["aovs"] + d["seconds"]["denoise"]
        return img, secs

    M0 = camera_path(model, 1, {"degrees": 0.0, "dolly": 0.0})[0]
    sensor = R.make_sensor(model.mi_scene, (16, 16), 1, SEED + 1, to_world=M0)
    img, _ = R.render_image(scene, integ, sensor, 1, SEED + 1)  # compiles the kernels
    if h["denoise"]:
        denoise_still(scene, sensor, img, 1, SEED + 1)
    return frame, load


def _peer_ladder(model, views, refs, res, spps) -> dict:
    """path and path + OIDN at each spp on every reference view: per spp the mean per-frame
    seconds and mean relMSE (less each reference's noise), and the per-view values."""
    from ...render import images as R
    from ...render.denoise import denoise_still
    from ..metrics import relmse

    integ = R.integrator_dict("path")
    warm = R.make_sensor(model.mi_scene, res, 1, 3, to_world=views[0])
    img, _ = R.render_image(model.mi_scene, integ, warm, 1, 3)
    denoise_still(model.mi_scene, warm, img, 1, 3)  # compiles the AOV kernel, loads OIDN
    out = {p: [] for p in PEERS}
    for spp in spps:
        rec = {p: {"seconds": [], "relmse": []} for p in PEERS}
        for M, ref in zip(views, refs, strict=True):
            sensor = R.make_sensor(model.mi_scene, res, spp, PATH_SEED, to_world=M)
            img, secs = R.render_image(model.mi_scene, integ, sensor, spp, PATH_SEED)
            d = denoise_still(model.mi_scene, sensor, img, spp, PATH_SEED)
            t_dn = secs + d["seconds"]["aovs"] + d["seconds"]["denoise"]
            for p, x, t in (("path", img, secs), ("path-oidn", d["image"], t_dn)):
                rec[p]["seconds"].append(t)
                rec[p]["relmse"].append(relmse(x, ref["image"]) - ref["noise"])
        for p in PEERS:
            out[p].append({"spp": spp, "seconds_per_frame": float(np.mean(rec[p]["seconds"])),
                           "relmse_vs_truth": float(np.mean(rec[p]["relmse"])),
                           "per_view": rec[p]})
    return out


def equal_time_rows(frames, discrad_totals, discrad_error, ladders) -> list[dict]:
    """Per ``N``: discrad's total time and mean relMSE, each peer's mean relMSE at that total
    time (its ladder's per-frame seconds x ``N``, log-log interpolation), the ratios
    ``peer / discrad`` and whether the peer's value was extrapolated."""
    from ..sweep import interp_loglog

    rows = []
    e = max(float(discrad_error), 1e-12)
    for n, t in zip(frames, discrad_totals, strict=True):
        row = {"frames": int(n), "discrad_seconds": float(t), "discrad_relmse": float(e)}
        for p, ladder in ladders.items():
            lad = sorted(ladder, key=lambda r: r["seconds_per_frame"])
            x = [n * r["seconds_per_frame"] for r in lad]
            y = [r["relmse_vs_truth"] for r in lad]
            v, extrap = interp_loglog(x, y, t)
            row[f"{p}_relmse"] = v
            row[f"ratio_{p}"] = v / e
            row[f"{p}_extrapolated"] = bool(extrap)
            row[f"{p}_spp_range"] = [lad[0]["spp"], lad[-1]["spp"]]
        rows.append(row)
    return rows


def compute_walkthrough(out: Path, cfg: dict, base: dict) -> dict:
    from ... import load_scene
    from ..metrics import relmse
    from .common import png

    model = load_scene(cfg["scene"])
    res = tuple(cfg["res"])
    load_start = list(os.getloadavg())
    views = camera_path(model, cfg["ref_views"], cfg)
    t0 = time.perf_counter()
    refs = [view_reference(model, M, res, cfg["ref_spp"]) for M in views]
    ref_s = time.perf_counter() - t0
    sol, solve_s, summary = _solve(model)
    hybrid = walk_defaults() if cfg["hybrid"] == "defaults" else \
        render_defaults() if cfg["hybrid"] == "render-defaults" else dict(cfg["hybrid"])
    frame, load_s = _hybrid(model, sol, hybrid)
    per_view = []
    for j, (M, ref) in enumerate(zip(views, refs, strict=True)):
        img, _ = frame(M, res)
        per_view.append(relmse(img, ref["image"]) - ref["noise"])
        if j in (0, len(views) // 2, len(views) - 1):
            png(img, out / f"discrad_view{j}.png")
            png(ref["image"], out / f"reference_view{j}.png")
    totals, frame_seconds = [], {}
    for n in cfg["frames"]:
        secs = [frame(M, res, SEED + 100 + i)[1] for i, M in enumerate(camera_path(model, n,
                                                                                   cfg))]
        frame_seconds[str(n)] = secs
        totals.append(solve_s + load_s + float(np.sum(secs)))
    ladders = _peer_ladder(model, views, refs, res, cfg["path_spp"])
    err = float(np.mean(per_view))
    rows = equal_time_rows(cfg["frames"], totals, err, ladders)
    return {"scene": cfg["scene"], "resolution": list(res), "hybrid": hybrid,
            "solve_seconds": solve_s, "load_seconds": load_s, "solve": {
                k: summary[k] for k in ("elements", "directions", "resolution", "voxel_size")
                if k in summary},
            "frame_seconds": frame_seconds, "discrad_relmse_per_view": per_view,
            "discrad_relmse": err, "ladders": ladders, "rows": rows,
            "reference_noise": [r["noise"] for r in refs],
            "references_cached": [r["cached"] for r in refs], "reference_seconds": ref_s,
            "views": [M.tolist() for M in views],
            "machine": {"cpus": os.cpu_count(), "load_average_start": load_start,
                        "load_average": list(os.getloadavg())}}


#: marker per N on the chart (cycled)
MARKERS = ("o", "s", "^", "D", "v", "P")
COLORS = {"discrad": "C3", "path": "C0", "path-oidn": "C2"}


def plot_walkthrough(d: dict, out: Path) -> list[str]:
    from ..charts import pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.8, 4.6), dpi=110)
    for i, row in enumerate(d["rows"]):
        n, mk = row["frames"], MARKERS[i % len(MARKERS)]
        for p in PEERS:
            lad = sorted(d["ladders"][p], key=lambda r: r["seconds_per_frame"])
            ax.plot([n * r["seconds_per_frame"] for r in lad],
                    [r["relmse_vs_truth"] for r in lad], "-" + mk, color=COLORS[p], ms=3.5,
                    lw=0.9, alpha=0.8, label=f"{p} (spp ladder)" if i == 0 else None)
        ax.plot([row["discrad_seconds"]], [row["discrad_relmse"]], mk, color=COLORS["discrad"],
                ms=8, label=f"discrad, N = {n}")
        ax.annotate(f"N={n}", (row["discrad_seconds"], row["discrad_relmse"]), fontsize=7,
                    xytext=(-6, -14 - 9 * i), textcoords="offset points", color="C3")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(f"total wall time for N views (s)  [{_machine(d)}]")
    ax.set_ylabel(f"mean relMSE over {len(d['views'])} views (less reference noise)")
    w, h = d["resolution"]
    ax.set_title(f"{d['scene']} {w}x{h} walkthrough: one solve + N hybrid frames against N "
                 "path / path + OIDN frames", fontsize=8)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=7)
    fig.tight_layout()
    png = out / "walkthrough.png"
    fig.savefig(png)
    plt.close(fig)
    return [str(png)] + _stills(out)


def _stills(out: Path) -> list[str]:
    """``views.png``: the references (top) over the hybrid's frames (bottom) of the stills the
    compute step wrote (first, middle and last reference view); none when there are none."""
    from PIL import Image

    refs = sorted(out.glob("reference_view*.png"), key=lambda p: int(p.stem[14:]))
    pairs = [(r, out / r.name.replace("reference", "discrad")) for r in refs]
    pairs = [(r, h) for r, h in pairs if h.is_file()]
    if not pairs:
        return []
    rows = [np.concatenate([np.asarray(Image.open(p).convert("RGB")) for p in col], axis=1)
            for col in zip(*pairs, strict=True)]
    path = out / "views.png"
    Image.fromarray(np.concatenate(rows, axis=0)).save(path)
    return [str(path)]


def _machine(d: dict) -> str:
    m = d.get("machine", {})
    load, start = m.get("load_average"), m.get("load_average_start")
    if not load:
        return "unknown"
    at = f"{start[0]:.1f} at the start, {load[0]:.1f} at the end" if start else f"{load[0]:.1f}"
    return f"{m.get('cpus', '?')} CPUs, 1-min load average {at}"


def verdict_walkthrough(d: dict) -> str:
    h = d["hybrid"]
    rows = d["rows"]
    n30 = next((r for r in rows if r["frames"] == 30), None)
    head = (f"One default solve ({d['solve_seconds']:.1f} s) and N hybrid frames "
            f"({h['spp']} spp, direct {h['direct']}, gather {h['gather']}, "
            f"{'denoised' if h['denoise'] else 'not denoised'}: `discrad flythrough`'s "
            f"defaults) "
            f"against N path and N path + OIDN frames at the same total wall time, "
            f"{d['scene']} {d['resolution'][0]}x{d['resolution'][1]}. relMSE: the mean over "
            f"k = {len(d['views'])} views evenly spread along the camera path, whatever N (a "
            f"frame's error does not depend on N; the N frames themselves are timed, not all "
            f"referenced), less each reference's own noise (references "
            f"{d['config']['ref_spp']} spp in {REF_PASSES} passes). Peers: N x their mean "
            f"per-frame time over the k views, interpolated log-log on their spp ladder "
            f"({d['config']['path_spp'][0]}-{d['config']['path_spp'][-1]} spp). Machine: "
            f"{_machine(d)}, shared with other work: timings are noisy.")
    if n30 is not None:
        ok = n30["ratio_path-oidn"] >= 4.0
        head += (f" Done-when (>= 4 against path + OIDN at N = 30): "
                 f"{n30['ratio_path-oidn']:.2f}x, {'met' if ok else 'NOT met'}"
                 f"{' (extrapolated)' if n30['path-oidn_extrapolated'] else ''}.")
    lines = [head, "", "| N | discrad s | discrad relMSE | path relMSE | x path | "
             "path+OIDN relMSE | x path+OIDN |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        mark = {p: "*" if r[f"{p}_extrapolated"] else "" for p in PEERS}
        lines.append(f"| {r['frames']} | {r['discrad_seconds']:.2f} | "
                     f"{r['discrad_relmse']:.2e} | {r['path_relmse']:.2e}{mark['path']} | "
                     f"{r['ratio_path']:.2f} | {r['path-oidn_relmse']:.2e}"
                     f"{mark['path-oidn']} | {r['ratio_path-oidn']:.2f} |")
    lines.append("")
    lines.append("\\* outside the peer's spp ladder: power-law extrapolation.")
    return "\n".join(lines)
