"""A tiny bright light: path-tracer noise versus discrad.

The Cornell box with its light shrunk about its centre at constant power (radiance x
``1 / scale^2``, :func:`tiny_light_scene`): the path tracer's error-versus-time ladder and the
discrad hybrid (direct light shot or gathered), compared at equal time.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .. import charts
from .. import metrics as M
from .common import hybrid, path_image, png, reference, solve
from .config import TITLES


def tiny_light_scene(out: Path, scale: float) -> Path:
    """The Cornell box with its light scaled by ``scale`` about its centre, the radiance
    multiplied by ``1 / scale^2`` (the same power); written as ``out/cbox-light-<scale>.xml``."""
    import xml.etree.ElementTree as ET

    from ...scene.model import resolve_scene

    src = resolve_scene("cornell-box")
    tree = ET.parse(src)
    root = tree.getroot()
    for s in root.iter("string"):
        if s.get("name") == "filename":
            s.set("value", str((src.parent / s.get("value")).resolve()))
    light = next(s for s in root.iter("shape") if s.get("id") == "light")
    V = np.array([[float(x) for x in line.split()[1:4]]
                  for line in open(next(s.get("value") for s in light.iter("string")
                                        if s.get("name") == "filename"))
                  if line.startswith("v ")])
    c = V.mean(0)
    tr = ET.SubElement(light, "transform", name="to_world")
    ET.SubElement(tr, "translate", value=f"{-c[0]:.9g}, {-c[1]:.9g}, {-c[2]:.9g}")
    ET.SubElement(tr, "scale", value=f"{scale:.9g}, 1, {scale:.9g}")
    ET.SubElement(tr, "translate", value=f"{c[0]:.9g}, {c[1]:.9g}, {c[2]:.9g}")
    rgb = next(e for e in light.iter("rgb") if e.get("name") == "radiance")
    rgb.set("value", ", ".join(f"{float(v) / scale**2:.9g}" for v in rgb.get("value").split(",")))
    path = out / f"cbox-light-{scale:g}.xml"
    tree.write(path)
    return path


def compute_tiny_light(out: Path, cfg: dict, base: dict) -> dict:
    from ... import load_scene
    from ..sweep import interp_loglog

    rows = []
    for s in cfg["scales"]:
        xml = tiny_light_scene(out, s)
        model = load_scene(str(xml))
        ref = reference(model, base["res"], base["ref_spp"])
        path_image(model, base["res"], 1)  # warm-up
        path = []
        for spp in cfg["path_spp"]:
            img, secs = path_image(model, base["res"], spp, seed=500 + spp)
            path.append({"spp": spp, "time": secs,
                         **M.all_metrics(img, ref["image"], ref["variance"])})
        row = {"scale": s, "path": path, "reference_noise": M.reference_noise(ref["image"],
                                                                             ref["variance"])}
        for mode in ("shoot", "discrete"):
            t0 = time.perf_counter()
            res = solve(model, resolution=cfg["resolution"], sphere_radius=cfg["sphere_radius"],
                         direct=mode)
            img, secs = hybrid(model, res, base["res"], cfg["spp"])
            t = time.perf_counter() - t0
            m = M.all_metrics(img, ref["image"], ref["variance"])
            pe, extra = interp_loglog([p["time"] for p in path],
                                      [p["relmse_vs_truth"] for p in path], t)
            row[mode] = {"time": t, **m, "path_error_at_equal_time": pe,
                         "equal_time_error_ratio": pe / max(m["relmse_vs_truth"], 1e-12),
                         "extrapolated": extra}
            png(img, out / f"discrad-{mode}-{s:g}.png")
        png(ref["image"], out / f"reference-{s:g}.png")
        pimg, _ = path_image(model, base["res"], cfg["path_spp"][0], seed=3)
        png(pimg, out / f"path-{cfg['path_spp'][0]}-{s:g}.png")
        rows.append(row)
        xml.unlink()
    return {"rows": rows, "path_spp": cfg["path_spp"]}


def plot_tiny_light(d: dict, out: Path) -> list[str]:
    plt = charts.pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.6), dpi=110)
    for i, row in enumerate(d["rows"]):
        c = f"C{i}"
        ax.plot([p["time"] for p in row["path"]], [p["relmse_vs_truth"] for p in row["path"]],
                "-o", color=c, ms=4, label=f"path, light x{row['scale']:g}")
        ax.plot(row["shoot"]["time"], max(row["shoot"]["relmse_vs_truth"], 1e-9), "*", color=c,
                ms=11, label=f"discrad, light x{row['scale']:g}")
        ax.plot(row["discrete"]["time"], max(row["discrete"]["relmse_vs_truth"], 1e-9), "x",
                color=c, ms=8, label=f"discrad direct discrete, x{row['scale']:g}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wall time, s")
    ax.set_ylabel("relMSE (reference noise removed)")
    ax.set_title(TITLES["tiny-light"] + " (same power)", fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(out / "tiny_light.png")
    plt.close(fig)
    s = d["rows"][-1]["scale"]
    panels = [(str(out / f"reference-{s:g}.png"), f"reference, light x{s:g}"),
              (str(out / f"path-{d['path_spp'][0]}-{s:g}.png"),
               f"path {d['path_spp'][0]} spp"),
              (str(out / f"discrad-shoot-{s:g}.png"), "discrad"),
              (str(out / f"discrad-discrete-{s:g}.png"), "discrad, direct discrete")]
    return [str(out / "tiny_light.png"),
            charts.image_grid(panels, out / "tiny_light_stills.png", ncols=4)]


def verdict_tiny_light(d: dict) -> str:
    big, small = d["rows"][0], d["rows"][-1]
    pb, ps_ = big["path"][-1]["relmse_vs_truth"], small["path"][-1]["relmse_vs_truth"]
    change = abs(ps_ / pb - 1)
    note = (f"Mitsuba's path tracer samples the light directly (next-event estimation), so its "
            f"error at {big['path'][-1]['spp']} spp changes by only {100 * change:.1f}% "
            f"({pb:.2e} -> {ps_:.2e}). " if change < 0.25 else
            f"Path's error at {big['path'][-1]['spp']} spp goes from {pb:.2e} to {ps_:.2e}. ")
    return note + (f"At the same power, shrinking the light from x{big['scale']:g} to "
            f"x{small['scale']:g} moves path's error at discrad's time from "
            f"{big['shoot']['path_error_at_equal_time']:.2e} to "
            f"{small['shoot']['path_error_at_equal_time']:.2e} and discrad's from "
            f"{big['shoot']['relmse_vs_truth']:.2e} to {small['shoot']['relmse_vs_truth']:.2e} "
            f"(equal-time ratio path / discrad {big['shoot']['equal_time_error_ratio']:.2f} -> "
            f"{small['shoot']['equal_time_error_ratio']:.2f}); gathering the direct light "
            f"instead (direct discrete) reaches {small['discrete']['relmse_vs_truth']:.2e} "
            f"with the small light.")
