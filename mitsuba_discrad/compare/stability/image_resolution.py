"""Image resolution: discrad versus path as the image grows (a figure, not a failure mode).

The Cornell box at 128 to 512 pixels wide (1024 in the full preset): discrad's solve does not
depend on the image, so each configuration is solved once (fastest of the repeats, kept in
memory) and rendered at every size; path's ladder is run at every size; the equal-time error and
equal-error time ratios per size.
"""

from __future__ import annotations

from pathlib import Path

from .. import charts
from .. import metrics as M
from .common import path_image, reference


def compute_image_resolution(out: Path, cfg: dict, base: dict) -> dict:
    from ... import load_scene
    from ..methods import solve_discrad, warm_up

    model = load_scene("cornell-box")
    sizes = cfg["sizes"]
    for W in sizes:
        warm_up(model, "path", (W, W), ("image-resolution", "path", W))
    warm_up(model, "discrad", (sizes[0], sizes[0]), ("image-resolution", "discrad"))
    # the solve does not depend on the image: once per configuration (fastest of the
    # repeats, its solution kept in memory), then one render per image size
    sols = []
    for spec in cfg["discrad"]:
        best = None
        for _ in range(cfg["repeats"]):
            r = solve_discrad(model, dict(spec, method="discrad"))
            total = r["seconds"]["solve"] + r["seconds"]["meshes"]
            if best is None or total < best[0]:
                best = (total, r["solution"], r["seconds"])
        sols.append({"solution": best[1], "seconds": best[2]})
    return _image_resolution_rows(model, cfg, sizes, sols)


def _image_resolution_rows(model, cfg, sizes, sols) -> dict:
    from ..methods import render_discrad
    from ..sweep import interp_loglog, time_for_error

    rows = []
    for W in sizes:
        ref = reference(model, (W, W), cfg["ref_spp"][str(W)])
        path = []
        for spp in cfg["path_spp"]:
            times = []
            for _ in range(cfg["repeats"]):
                img, secs = path_image(model, (W, W), spp, seed=700 + spp)
                times.append(secs)
            path.append({"spp": spp, "time": min(times), "times": times,
                         **M.all_metrics(img, ref["image"], ref["variance"])})
        row = {"size": W, "path": path, "discrad": [],
               "reference_noise": M.reference_noise(ref["image"], ref["variance"])}
        pt = [p["time"] for p in path]
        pe = [p["relmse_vs_truth"] for p in path]
        for k, spec in enumerate(cfg["discrad"]):
            img, render_s = render_discrad(model, sols[k]["solution"], spec, (W, W), seed=5)
            m = M.all_metrics(img, ref["image"], ref["variance"])
            common = sols[k]["seconds"]
            t = common["solve"] + common["meshes"] + render_s
            e = max(m["relmse_vs_truth"], 1e-12)
            p_at_t, x1 = interp_loglog(pt, pe, t)
            t_at_e, x2 = time_for_error(pt, pe, e)
            row["discrad"].append({
                "spec": spec, "time": t, "seconds": {"solve": common["solve"],
                                                     "meshes": common["meshes"],
                                                     "render": render_s},
                **m, "path_error_at_equal_time": p_at_t, "equal_time_error_ratio": p_at_t / e,
                "path_time_at_equal_error": t_at_e, "equal_error_time_ratio": t_at_e / t,
                "extrapolated": bool(x1 or x2)})
        rows.append(row)
    return {"rows": rows}


def _cfg_label(spec):
    return (f"r{spec['resolution']} R{spec['sphere_radius']:g}"
            + (" uniform" if spec.get("mesh") == "uniform" else ""))


def plot_image_resolution(d: dict, out: Path) -> list[str]:
    sizes = [r["size"] for r in d["rows"]]
    series = []
    for k, spec in enumerate(d["rows"][0]["discrad"]):
        lab = _cfg_label(spec["spec"])
        series.append({"x": sizes, "y": [r["discrad"][k]["equal_time_error_ratio"]
                                         for r in d["rows"]],
                       "label": f"{lab}: equal-time error ratio", "color": f"C{k}"})
        series.append({"x": sizes, "y": [r["discrad"][k]["equal_error_time_ratio"]
                                         for r in d["rows"]],
                       "label": f"{lab}: equal-error time ratio", "color": f"C{k}",
                       "style": "--s"})
    return [charts.xy_chart(series, out / "image_resolution.png", "image width = height "
                            "(pixels)", "path / discrad (> 1: discrad better)",
                            "Cornell box: discrad versus path as the image grows",
                            logx=True, logy=True, hlines=[(1.0, "parity")],
                            note="discrad's solve is per scene; path's cost is per pixel")]


def verdict_image_resolution(d: dict) -> str:
    parts = []
    for k, spec in enumerate(d["rows"][0]["discrad"]):
        r = [(row["size"], row["discrad"][k]) for row in d["rows"]]
        parts.append(f"{_cfg_label(spec['spec'])}: "
                     + ", ".join(f"{W}x{W} {x['equal_time_error_ratio']:.1f}x" for W, x in r))
    return ("Equal-time error ratio of path over discrad by image size ("
            + "; ".join(parts) + "): discrad's solve does not depend on the image, so its "
            "advantage grows with the pixel count.")
