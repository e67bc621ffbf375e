"""Reflectance up to 0.99 in the furnace: sweeps and error.

``scenes/furnace.xml`` (a closed, uniformly emitting and reflecting enclosure, exact radiance
``Le / (1 - rho)``) at rho 0.5 to 0.99, with the Jacobi and Gauss-Seidel solvers: sweeps to
convergence and the elements' relative error.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import charts
from .common import solve
from .config import TITLES


def compute_reflectance(out: Path, cfg: dict, base: dict) -> dict:
    from ... import load_scene

    rows = []
    for rho in cfg["rhos"]:
        model = load_scene("furnace", rho=f"{rho:.9g}")
        exact = 1.0 / (1.0 - rho)
        for solver in cfg["solvers"]:
            res = solve(model, resolution=cfg["resolution"], sphere_radius=cfg["sphere_radius"],
                         solver=solver)
            L = res.L.mean(1)
            rel = np.abs(L - exact) / exact
            rows.append({"rho": rho, "solver": solver, "iterations": res.solve.iterations,
                         "converged": bool(res.solve.converged), "exact": exact,
                         "mean": float(np.average(L, weights=res.elements.area)),
                         "max_rel_error": float(rel.max()),
                         "mean_rel_error": float(np.average(rel, weights=res.elements.area)),
                         "solve_seconds": res.seconds["solve"], "tol": res.params.tol,
                         "max_iterations": res.params.max_iterations})
    return {"rows": rows}


def plot_reflectance(d: dict, out: Path) -> list[str]:
    series = []
    for solver in sorted({r["solver"] for r in d["rows"]}):
        rs = [r for r in d["rows"] if r["solver"] == solver]
        x = [1 / (1 - r["rho"]) for r in rs]
        series.append({"x": x, "y": [r["iterations"] for r in rs],
                       "label": f"{solver}: sweeps"})
        series.append({"x": x, "y": [max(r["max_rel_error"], 1e-9) for r in rs],
                       "label": f"{solver}: max relative error", "style": "--s"})
    return [charts.xy_chart(series, out / "reflectance.png", "1 / (1 - rho)",
                            "sweeps; max relative error", TITLES["reflectance"], logx=True,
                            logy=True, note="exact: Le / (1 - rho); stopping at the default "
                            f"tol {d['rows'][0]['tol']:g}")]


def verdict_reflectance(d: dict) -> str:
    parts = []
    for solver in sorted({r["solver"] for r in d["rows"]}):
        rs = sorted((r for r in d["rows"] if r["solver"] == solver), key=lambda r: r["rho"])
        a, b = rs[0], rs[-1]
        ea = abs(a["mean"] - a["exact"]) / a["exact"]
        eb = abs(b["mean"] - b["exact"]) / b["exact"]
        trend = "grows" if eb > 1.5 * ea else ("shrinks" if eb < ea / 1.5 else "stays")
        parts.append(f"{solver} needs {a['iterations']} sweeps at rho {a['rho']:g} and "
                     f"{b['iterations']} at {b['rho']:g}"
                     + ("" if b["converged"] else " (not converged)")
                     + f"; the mean radiance's error {trend} from {ea:.1e} to {eb:.1e}")
    worst = max(d["rows"], key=lambda r: r["max_rel_error"])
    rhos = [r["rho"] for r in d["rows"]]
    grow = (1 - min(rhos)) / (1 - max(rhos))
    return ("; ".join(parts) + f" (1 / (1 - rho) grows {grow:.0f}x). Single elements are off "
            f"by up to {worst['max_rel_error']:.1e} (rho {worst['rho']:g}, {worst['solver']}); "
            f"stopping at a relative change of {d['rows'][0]['tol']:g} between sweeps leaves "
            f"an error of order tol x rho / (1 - rho).")
