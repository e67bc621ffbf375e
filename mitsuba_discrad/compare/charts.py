"""The plot step: matplotlib charts (Agg backend) drawn from the compute step's JSON and PNGs.

Nothing here renders or solves; every function reads a ``compare.json`` dict (written by
:func:`.report.compute_compare`) or a stability item's JSON, and writes one PNG.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

COLORS = {"discrad": "C0", "path": "C1", "bake": "C2", "ptracer": "C3",
          "discrad (direct discrete)": "C4", "path-oidn": "C5"}
NAMES = {"discrad": "discrad hybrid (solve + render)", "path": "Mitsuba path",
         "bake": "vertex bake (MC, same display)", "ptracer": "Mitsuba ptracer",
         "discrad (direct discrete)": "discrad, direct discrete",
         "path-oidn": "Mitsuba path + OIDN (albedo, normal AOVs)"}
METRIC_NAMES = {"relmse_vs_truth": "relMSE (reference noise removed)", "relmse": "relMSE",
                "rmse": "RMSE", "ssim": "1 - SSIM", "flip": "FLIP (LDR, mean)"}


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _value(m: dict, metric: str) -> float:
    v = m[metric]
    return 1.0 - v if metric == "ssim" else v


def _point_label(spec: dict) -> str:
    m = spec["method"]
    if m == "discrad":
        s = f"r{spec.get('resolution')} R{spec.get('sphere_radius'):g}"
        return s + (" u" if spec.get("mesh") == "uniform" else "")
    if m == "bake":
        return f"{spec.get('samples')}"
    return f"{spec.get('spp')}"


def error_vs_time(cmp: dict, png, metric: str = "relmse_vs_truth", title: str | None = None
                  ) -> str:
    """Error versus wall time, log-log, one line per method (discrad: its Pareto front, every
    configuration as a point); the crossover and the headline's equal-time point marked."""
    plt = pyplot()
    agg = cmp["aggregate"]
    fig, ax = plt.subplots(figsize=(7.5, 5.2), dpi=110)
    for label, pts in agg["curves"].items():
        c = COLORS.get(label, "k")
        t = np.array([p["time"] for p in pts])
        e = np.array([max(_value(p["metrics"], metric), 1e-9) for p in pts])
        front = set(agg["pareto"].get(label, []))
        if label.startswith("discrad"):
            ax.scatter(t, e, color=c, s=18, alpha=0.6)
            f = [i for i, p in enumerate(pts) if p["name"] in front]
            ax.plot(t[f], e[f], "-o", color=c, label=NAMES.get(label, label) + " (Pareto front)")
        else:
            ax.plot(t, e, "-o", color=c, label=NAMES.get(label, label), ms=4)
        for p, ti, ei in zip(pts, t, e, strict=True):
            ax.annotate(_point_label(p["spec"]), (ti, ei), fontsize=6, color=c,
                        xytext=(3, 3), textcoords="offset points")
    h = agg.get("headline")
    if h and metric == agg["metric"]:
        x = h["crossover_time"]
        ax.axvline(x, color="0.5", ls="--", lw=0.8)
        ax.axhline(h["crossover_error"], color="C0", ls=":", lw=0.8)
        ax.annotate(f"crossover: path beats the lowest-error\ndiscrad run after {x:.3g} s",
                    (x, h["crossover_error"]), fontsize=7, xytext=(-4, 6), ha="right",
                    textcoords="offset points")
        b = h["best_equal_time"]
        ax.plot([b["time"], b["time"]], [b["error"], b["baseline_error_at_equal_time"]],
                color="k", lw=1.2)
        ax.annotate(f"equal time: path / discrad = {b['equal_time_error_ratio']:.2g}x",
                    (b["time"], np.sqrt(b["error"] * b["baseline_error_at_equal_time"])),
                    fontsize=7, xytext=(5, 0), textcoords="offset points")
    eq = (cmp.get("headline") or {}).get("path_equal_time_run")
    if eq and metric == agg["metric"]:
        ax.plot(eq["time"], max(eq["error"], 1e-9), "*", color=COLORS["path"], ms=12,
                label=f"path at discrad's time, measured ({eq['spp']} spp)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wall time, s (discrad: solve + display meshes + render)")
    ax.set_ylabel(METRIC_NAMES.get(metric, metric))
    ax.set_title(title or f"{cmp['scene']} {cmp['res'][0]}x{cmp['res'][1]}: error versus time")
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(png)
    plt.close(fig)
    return str(png)


def metrics_grid(cmp: dict, png) -> str:
    """relMSE, RMSE, 1 - SSIM and FLIP versus time (log-log), one line per method."""
    plt = pyplot()
    agg = cmp["aggregate"]
    fig, axes = plt.subplots(2, 2, figsize=(9, 6.5), dpi=100)
    for ax, metric in zip(axes.ravel(), ("relmse", "rmse", "ssim", "flip"), strict=True):
        for label, pts in agg["curves"].items():
            t = [p["time"] for p in pts]
            e = [max(_value(p["metrics"], metric), 1e-9) for p in pts]
            style = "o" if label.startswith("discrad") else "-o"
            ax.plot(t, e, style, color=COLORS.get(label, "k"), ms=3,
                    label=NAMES.get(label, label))
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(METRIC_NAMES[metric] + " vs time", fontsize=9)
        ax.grid(True, which="both", alpha=0.25)
    axes[0, 0].legend(fontsize=6)
    fig.supxlabel("wall time, s")
    fig.tight_layout()
    fig.savefig(png)
    plt.close(fig)
    return str(png)


def equal_time_chart(cmp: dict, png) -> str:
    """Per run (not path): path's error at the same time / the run's error, and path's time to
    the same error / the run's time (log scale; > 1: the run beats path)."""
    plt = pyplot()
    runs = sorted(cmp["aggregate"]["runs"], key=lambda r: (r["method"], r["time"]))
    if not runs:
        return ""
    fig, ax = plt.subplots(figsize=(7.5, 0.9 + 0.28 * len(runs)), dpi=110)
    y = np.arange(len(runs))
    a = [r["equal_time_error_ratio"] for r in runs]
    b = [r["equal_error_time_ratio"] for r in runs]
    ax.barh(y - 0.2, a, 0.4, color="C0", label="equal time: path error / method error")
    ax.barh(y + 0.2, b, 0.4, color="C2", label="equal error: path time / method time")
    ax.set_yticks(y, [f"{r['method']} {_point_label(r['spec'])}"
                      + (" *" if r["extrapolated"] else "") for r in runs], fontsize=7)
    ax.axvline(1.0, color="k", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("ratio (> 1: better than path; * = path's curve extrapolated)")
    ax.legend(fontsize=7)
    ax.grid(True, axis="x", which="both", alpha=0.25)
    ax.set_title(f"{cmp['scene']}: equal-time and equal-error summary", fontsize=9)
    fig.tight_layout()
    fig.savefig(png)
    plt.close(fig)
    return str(png)


def image_grid(panels: list[tuple[str, str]], png, ncols: int = 4, title: str | None = None
               ) -> str:
    """Side-by-side stills: ``panels`` = [(image path, caption)], ``ncols`` per row."""
    from PIL import Image

    plt = pyplot()
    n = len(panels)
    nrows = (n + ncols - 1) // ncols
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.0 * ncols, 3.2 * nrows), dpi=100,
                             squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, (path, caption) in zip(axes.ravel(), panels, strict=False):
        if path and Path(path).is_file():
            ax.imshow(np.asarray(Image.open(path)), interpolation="nearest")
        ax.set_title(caption, fontsize=7)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(png)
    plt.close(fig)
    return str(png)


def xy_chart(series: list[dict], png, xlabel: str, ylabel: str, title: str,
             logx: bool = False, logy: bool = False, hlines=(), note: str | None = None) -> str:
    """A generic line chart for the stability items: ``series`` = [{x, y, label, style}]."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.8, 4.4), dpi=110)
    for s in series:
        ax.plot(s["x"], s["y"], s.get("style", "-o"), label=s["label"], ms=4,
                color=s.get("color"))
    for y, label in hlines:
        ax.axhline(y, color="0.4", ls="--", lw=0.8)
        ax.annotate(label, (ax.get_xlim()[0], y), fontsize=7, xytext=(3, 3),
                    textcoords="offset points")
    if logx:
        ax.set_xscale("log")
    if logy:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=7)
    if note:
        fig.text(0.01, 0.01, note, fontsize=6, color="0.3")
    fig.tight_layout()
    fig.savefig(png)
    plt.close(fig)
    return str(png)
