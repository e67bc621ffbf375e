"""The hybrid's render modes against Mitsuba's ``path`` and path + OIDN: one error-versus-time
chart with a Pareto front per mode, and the crossover check (issue 13).

A *mode* is the ``discrad`` integrator's ``direct`` (radiosity: the solve's light as is;
render: the direct light per pixel by emitter sampling + MIS) and ``gather`` (final-gather rays
per camera-visible diffuse hit), each render scored as it is and denoised (OIDN with albedo
and normal AOVs, :func:`~mitsuba_discrad.render.denoise.denoise_still`): two curves per
(direct, gather).  The ladders are :data:`~.presets.MODE_LADDERS` (solves x spp per mode).

Wall time of a hybrid run (from the loaded scene to the image): solve + display meshes +
in-memory solution (:func:`.methods.solve_discrad`) + scene substitution + render
(+ AOVs + OIDN when denoised).  One solve serves every render of it; each run is charged the
whole solve, as if it ran alone.  Peers: :func:`~mitsuba_discrad.render.denoise.denoised_path`
per spp (path's time: its render; path + OIDN's: render + AOVs + denoise; the same noisy image).
Every kernel is compiled by an untimed 1-spp render first; the peers are timed
``peer_repeats`` times (default 2: before and after the hybrid's runs), the hybrid
``hybrid_repeats`` times (default 2: the whole ladder, solves included, again at the end), the
fastest of each run kept (:func:`merge_fastest`).

Error: relMSE against the cached ``path`` reference less the reference's own noise
(:func:`.metrics.reference_noise`, stated in the data).  The Pareto front of a curve: its runs
that no faster run of the same curve beats in error (:func:`.sweep.pareto`).  The *crossover
check* (:func:`crossover_check`), from the stored numbers alone: at each path rung's wall time
``t``, the best hybrid run of any mode at or below ``t`` against path's error at that rung
(wins / loses; ``no run`` before the first hybrid image), and path + OIDN's best run at or
below ``t`` likewise; then on a dense log grid of times up to path's last rung, path's curve
interpolated in log-log (:func:`.sweep.interp_loglog`) against the hybrid's best so far
(:func:`dense_check`): the times the hybrid is not below, when it catches up if it starts
above, and the crossover (the peer overtakes it after it has been below; None: never).  *No
crossover* (``no_crossover``) is strict: not one path rung lost and not one grid time with the
hybrid's best at or above path's error, from the first hybrid image to path's last rung.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from ..files import write_json
from .presets import MODE_LADDERS

FLOOR = 1e-12
SEED = 1000
PATH, OIDN = "path", "path + OIDN"
#: figure items: ``modes-<scene>``, in folders ``figure-modes-<scene>``
ITEMS = tuple(f"modes-{s}" for s in MODE_LADDERS["quick"]["scenes"])


def title(item: str, data: dict | None = None) -> str:
    """The figure's title (with ``data``: its image size)."""
    size = f" {data['res'][0]}x{data['res'][1]}" if data else ""
    return (f"Render modes on the {item.removeprefix('modes-')}{size}: error versus time, a "
            f"Pareto front per mode, against path and path + OIDN")


def folder(item: str) -> str:
    """The report folder of a modes item."""
    return f"figure-{item}"


def mode_label(direct: str, gather: int, denoise: bool) -> str:
    """``radiosity g0``, ``render g1 + OIDN``, ..."""
    return f"{direct} g{int(gather)}" + (" + OIDN" if denoise else "")


def default_label() -> str:
    """The curve of ``discrad render``'s defaults."""
    from ..render import images as R
    from ..render.denoise import denoiser_available

    return mode_label(R.DEFAULT_DIRECT, R.DEFAULT_GATHER, bool(denoiser_available()))


def _score(img, ref: dict) -> dict:
    from . import metrics as M

    rel = M.relmse(img, ref["image"])
    return {"relmse": rel, "error": rel - ref["noise"],
            "brightness": M.brightness_ratio(img, ref["image"])}


# --------------------------------------------------------------------------------------------
# compute


def peer_runs(model, res, spps, ref: dict, log=print) -> list[dict]:
    """path and path + OIDN at each spp (one render each, denoised for the second)."""
    from ..render.denoise import denoised_path

    denoised_path(model.mi_scene, tuple(res), 1, SEED + 7)  # compile, untimed
    runs = []
    for spp in spps:
        r = denoised_path(model.mi_scene, tuple(res), int(spp), SEED)
        s = r["seconds"]
        load = os.getloadavg()[0]
        runs.append({"label": PATH, "kind": "peer", "spp": int(spp), "time": s["render"],
                     "seconds": {"render": s["render"]}, "load": load,
                     **_score(r["noisy"], ref)})
        runs.append({"label": OIDN, "kind": "peer", "spp": int(spp), "time": s["total"],
                     "seconds": s, "load": load, **_score(r["image"], ref)})
        log(f"path {spp} spp: {s['render']:.2f} s, + OIDN {s['total']:.2f} s")
    return runs


def merge_fastest(runs: list[dict], again: list[dict]) -> None:
    """Keep each run's fastest timing of ``runs`` and its repeat ``again`` (a run is its label,
    spp and solve; the same seed, so the same image; ``times``: every timing)."""
    by = {(r["label"], r["spp"], r.get("solve")): r for r in runs}
    for b in again:
        a = by[(b["label"], b["spp"], b.get("solve"))]
        a["times"] = a.get("times", [a["time"]]) + [b["time"]]
        if b["time"] < a["time"]:
            a.update(time=b["time"], seconds=b["seconds"], load=b["load"])


def _mode_renders(model, scene, sol, mode: dict, res, base: dict, ref: dict, log) -> list:
    """Every spp of one mode on one solve: the noisy and the denoised run of each render."""
    from ..render import images as R
    from ..render.denoise import denoise_still

    direct, gather = mode["direct"], int(mode["gather"])
    if direct == "render" or gather:
        R.check_indirect(sol, "direct" if direct == "render" else "gather")
    integ = R.integrator_dict("discrad", direct=direct, gather=gather,
                              gather_min_distance=R.gather_cutoff(sol) if gather else None)
    warm = R.make_sensor(model.mi_scene, tuple(res), 1, SEED + 7)
    img, _ = R.render_image(scene, integ, warm, 1, SEED + 7)  # compile, untimed
    denoise_still(scene, warm, img, 1, SEED + 7)
    t0 = sum(base["seconds"].values())
    runs = []
    for spp in mode["spp"]:
        sensor = R.make_sensor(model.mi_scene, tuple(res), int(spp), SEED)
        img, secs = R.render_image(scene, integ, sensor, int(spp), SEED)
        d = denoise_still(scene, sensor, img, int(spp), SEED)
        common = {"kind": "hybrid", "direct": direct, "gather": gather, "spp": int(spp),
                  "load": os.getloadavg()[0],
                  "solve": base["solve"], "solve_params": base["params"], "stats": base["stats"]}
        noisy = {**common, "label": mode_label(direct, gather, False), "denoise": False,
                 "time": t0 + secs, "seconds": {**base["seconds"], "render": secs},
                 **_score(img, ref)}
        dn = {**common, "label": mode_label(direct, gather, True), "denoise": True,
              "time": t0 + secs + d["seconds"]["aovs"] + d["seconds"]["denoise"],
              "seconds": {**base["seconds"], "render": secs, **d["seconds"]},
              **_score(d["image"], ref)}
        runs += [noisy, dn]
        log(f"{base['solve']} {noisy['label']} {spp} spp: {noisy['time']:.2f} s relMSE "
            f"{noisy['error']:.2e}; + OIDN {dn['time']:.2f} s {dn['error']:.2e}")
    return runs


def hybrid_runs(model, res, cfg: dict, ref: dict, log=print) -> list[dict]:
    """Every mode's rungs; one solve at a time, shared by the modes that use it."""
    from ..solution.binding import substitute
    from .methods import solve_discrad, warm_up
    warm_up(model, "discrad", tuple(res), ("modes", id(model), tuple(res)))
    runs = []
    for name, params in cfg["solves"].items():
        modes = [m for m in cfg["modes"] if name in m["solves"]]
        if not modes:
            continue
        out = solve_discrad(model, dict(params))
        t0 = time.perf_counter()
        scene = substitute(model, out["solution"])
        secs = {"solve": out["seconds"]["solve"], "meshes": out["seconds"]["meshes"],
                "load": time.perf_counter() - t0}
        stats = {k: out["stats"][k] for k in ("elements", "directions", "resolution", "faces")}
        base = {"solve": name, "params": params, "seconds": secs, "stats": stats}
        log(f"solve {name}: {secs['solve']:.2f} s + meshes {secs['meshes']:.2f} s, {stats}")
        for m in modes:
            runs += _mode_renders(model, scene, out["solution"], m, res, base, ref, log)
        del out, scene
    return runs


def compute(item: str, out_dir, preset: str = "quick") -> dict:
    """The compute step as ``discrad report`` runs it: ``out_dir`` emptied first."""
    import shutil

    if Path(out_dir).exists():
        shutil.rmtree(out_dir)
    return compute_modes(item, out_dir, preset, log=lambda s: None)


def compute_modes(item: str, out_dir, preset: str = "quick", cfg: dict | None = None,
                  log=print) -> dict:
    """The compute step of one modes figure: reference, peers, every mode's rungs, the fronts
    and the crossover check; writes ``data.json`` and PNG stills into ``out_dir``."""
    from .. import load_scene
    from . import metrics as M
    from .stability.common import png

    cfg = dict(cfg or MODE_LADDERS[preset])
    scene = item.removeprefix("modes-")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    load0 = os.getloadavg()[0]
    res = tuple(cfg["res"])
    model = load_scene(scene)
    from .references import reference_image

    r = reference_image(model, int(cfg["ref_spp"]), res)
    ref = {"image": r["image"], "noise": M.reference_noise(r["image"], r["variance"])}
    png(r["image"], out / "reference.png")
    runs = peer_runs(model, res, cfg["path"], ref, log)
    runs += hybrid_runs(model, res, cfg, ref, log)
    for _ in range(int(cfg.get("peer_repeats", 2)) - 1):  # the peers again, after the hybrid
        merge_fastest(runs, peer_runs(model, res, cfg["path"], ref, log))
    for _ in range(int(cfg.get("hybrid_repeats", 2)) - 1):  # and the hybrid again, last
        merge_fastest(runs, hybrid_runs(model, res, cfg, ref, log))
    data = {"item": item, "scene": scene, "preset": preset, "res": list(res),
            "config": {k: v for k, v in cfg.items() if k != "scenes"},
            "reference": {"spp": int(cfg["ref_spp"]), "relmse_noise": ref["noise"],
                          "seconds": r["meta"]["seconds"], "cached": bool(r["cached"])},
            "default_label": default_label(), "runs": runs}
    data.update(analyse(runs))
    data.update({"seconds": time.perf_counter() - t_start, "cpu_count": os.cpu_count(),
                 "load_average": [load0, os.getloadavg()[0]],
                 "created": time.strftime("%Y-%m-%d %H:%M:%S")})
    write_json(data, out / "data.json")
    return data


# --------------------------------------------------------------------------------------------
# analysis: from the stored numbers only


def _err(run: dict) -> float:
    return max(float(run["error"]), FLOOR)


def curves(runs: list[dict]) -> dict:
    """``{label: [run indices sorted by time]}``."""
    out: dict[str, list[int]] = {}
    for i in sorted(range(len(runs)), key=lambda i: runs[i]["time"]):
        out.setdefault(runs[i]["label"], []).append(i)
    return out


def fronts(runs: list[dict]) -> dict:
    """``{label: [run indices on its Pareto front, by time]}`` (:func:`.sweep.pareto`)."""
    from .sweep import pareto

    out = {}
    for label, idx in curves(runs).items():
        e = [_err(runs[i]) for i in idx]
        out[label] = [idx[k] for k in pareto([runs[i]["time"] for i in idx], e)]
    return out


def best_at(runs: list[dict], t: float, kind=None, label=None):
    """The index of the lowest-error run at or below time ``t`` (of ``kind`` / ``label``), or
    None."""
    ok = [i for i, r in enumerate(runs) if r["time"] <= t
          and (kind is None or r["kind"] == kind) and (label is None or r["label"] == label)]
    return min(ok, key=lambda i: _err(runs[i])) if ok else None


def crossover_check(runs: list[dict], grid: int = 96) -> dict:
    """At each path rung's time, the best hybrid run (any mode) and the best path + OIDN run at
    or below it against path's error; the dense check (see the module docstring)."""
    path = sorted((i for i, r in enumerate(runs) if r["label"] == PATH),
                  key=lambda i: runs[i]["time"])
    rungs = []
    for p in path:
        t, e = runs[p]["time"], _err(runs[p])
        h, o = best_at(runs, t, kind="hybrid"), best_at(runs, t, label=OIDN)
        eh = _err(runs[h]) if h is not None else None
        eo = _err(runs[o]) if o is not None else None
        rungs.append({
            "spp": runs[p]["spp"], "time": t, "path_error": e, "hybrid_run": h,
            "hybrid_label": runs[h]["label"] if h is not None else None,
            "hybrid_error": eh, "hybrid_time": runs[h]["time"] if h is not None else None,
            "path_oidn_run": o, "path_oidn_error": eo,
            "vs_path": "no run" if eh is None else ("wins" if eh < e else "loses"),
            "ratio_path": e / eh if eh else None,
            "vs_path_oidn": "no run" if eh is None else ("wins" if eh < (eo or np.inf)
                                                        else "loses"),
            "ratio_path_oidn": eo / eh if (eh and eo) else None})
    hyb = [i for i, r in enumerate(runs) if r["kind"] == "hybrid"]
    out = {"rungs": rungs, "crossover_vs_path": None, "crossover_vs_path_oidn": None,
           "grid": grid}
    if not hyb or len(path) < 2:
        out["no_crossover"] = None
        return out
    t0 = min(runs[i]["time"] for i in hyb)
    t1 = runs[path[-1]]["time"]
    on = sorted((i for i, r in enumerate(runs) if r["label"] == OIDN),
                key=lambda i: runs[i]["time"])
    for name, peer in (("path", path), ("path_oidn", on)):
        dense = dense_check(runs, peer, t0, t1, grid) if len(peer) >= 2 and t1 > t0 else None
        out[f"dense_vs_{name}"] = dense
        out[f"crossover_vs_{name}"] = dense["crossover"] if dense else None
    # tested only where some path rung has a hybrid run at or below its time; strict: not one
    # rung lost and not one losing time on the grid
    tested = any(r["hybrid_run"] is not None for r in rungs)
    dp = out["dense_vs_path"]
    out["no_crossover"] = (None if not tested else not (dp and dp["losing"])
                           and all(r["vs_path"] != "loses" for r in rungs))
    return out


def dense_check(runs: list[dict], peer: list[int], t0: float, t1: float, grid: int) -> dict:
    """On ``grid`` log-spaced times from ``t0`` to ``t1``: the peer's error interpolated in
    log-log on its monotone envelope against the best hybrid run at or below each time.

    Returns ``{"losing": [[t_a, t_b], ...]`` (grid times where the hybrid is not below),
    ``"never_below"``, ``"catch_up"`` (when the hybrid starts above the peer: the first grid
    time it is below, None if never), ``"crossover"`` (the first grid time, after the hybrid
    has been below, from which it is not: the peer overtakes; None if never)}.
    """
    from .sweep import interp_loglog

    ct = [runs[i]["time"] for i in peer]
    ce = np.minimum.accumulate([_err(runs[i]) for i in peer])
    times = np.geomspace(t0, t1, grid)
    lose = [_err(runs[best_at(runs, t * (1 + 1e-9), kind="hybrid")])
            >= interp_loglog(ct, ce, t)[0] for t in times]
    losing, a = [], None
    for k, x in enumerate(lose + [False]):
        if x and a is None:
            a = k
        elif not x and a is not None:
            losing.append([float(times[a]), float(times[k - 1])])
            a = None
    catch_up = None
    if lose[0]:
        catch_up = next((float(times[k]) for k, x in enumerate(lose) if not x), None)
    crossover = next((float(times[k]) for k in range(1, grid) if lose[k] and not lose[k - 1]),
                     None)
    return {"losing": losing, "catch_up": catch_up, "crossover": crossover,
            "never_below": bool(all(lose))}


def analyse(runs: list[dict]) -> dict:
    """``fronts`` (indices into ``runs``) and ``crossover`` (:func:`crossover_check`)."""
    return {"fronts": fronts(runs), "crossover": crossover_check(runs)}


# --------------------------------------------------------------------------------------------
# plot


def _style(label: str) -> dict:
    colors = {"radiosity g0": "C0", "render g0": "C4", "render g1": "C2", "render g4": "C3"}
    base = label.removesuffix(" + OIDN")
    c = colors.get(base, f"C{5 + len(base) % 4}")
    if label == OIDN:
        return {"color": "0.45", "ls": "-", "marker": "s"}
    if label == PATH:
        return {"color": "k", "ls": "--", "marker": "o"}
    return {"color": c, "ls": "-" if label.endswith("OIDN") else ":", "marker": "o"}


def _short(d: dict | None) -> str:
    if not d:
        return "not checked"
    if not d["losing"]:
        return "hybrid below at every time"
    parts = [f"hybrid below from {d['catch_up']:.3g} s"] if d["catch_up"] else []
    parts += [f"peer overtakes at {d['crossover']:.3g} s"] if d["crossover"] else []
    return ", ".join(parts) or "hybrid never below"


def plot_modes(data: dict, out) -> list[str]:
    """The chart (``modes.png``): every run a faint point, every curve's Pareto front a line,
    log-log; the defaults' curve marked."""
    from . import charts

    plt = charts.pyplot()
    out = Path(out)
    runs = data["runs"]
    fig, ax = plt.subplots(figsize=(8.2, 5.6), dpi=110)
    for label, idx in curves(runs).items():
        st = _style(label)
        t = [runs[i]["time"] for i in idx]
        e = [_err(runs[i]) for i in idx]
        ax.scatter(t, e, color=st["color"], s=10, alpha=0.35)
        f = data["fronts"][label]
        name = label + (" (defaults)" if label == data.get("default_label") else "")
        if runs[idx[0]]["kind"] == "peer":
            name += " (spp " + ", ".join(str(runs[i]["spp"]) for i in idx) + ")"
        ax.plot([runs[i]["time"] for i in f], [_err(runs[i]) for i in f], ls=st["ls"],
                marker=st["marker"], color=st["color"], ms=4,
                lw=2.0 if label == data.get("default_label") else 1.2, label=name)
    for r in data["crossover"]["rungs"]:
        ax.axvline(r["time"], color="0.85", lw=0.6, zorder=0)
    hyb = sorted((r for r in runs if r["kind"] == "hybrid"), key=lambda r: r["time"])
    if hyb:  # the best hybrid run at or below each time, any mode: what the check compares
        ax.step([r["time"] for r in hyb] + [max(r["time"] for r in runs)],
                list(np.minimum.accumulate([_err(r) for r in hyb])) + [min(map(_err, hyb))],
                where="post", color="m", lw=0.8, alpha=0.6, label="best hybrid so far (any mode)")
    c = data["crossover"]
    msg = ("no crossover with path up to its last rung" if c.get("no_crossover")
           else "not tested (no hybrid run in path's ladder)" if c.get("no_crossover") is None
           else "vs path: " + _short(c.get("dense_vs_path")))
    msg += "; vs path + OIDN: " + _short(c.get("dense_vs_path_oidn"))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wall time, s (hybrid: solve + meshes + render [+ AOVs + OIDN])")
    ax.set_ylabel(f"relMSE (reference {data['reference']['spp']} spp, its noise "
                  f"{data['reference']['relmse_noise']:.1e} subtracted)")
    ax.set_title(f"{data['scene']} {data['res'][0]}x{data['res'][1]}: Pareto front per mode\n"
                 f"{msg}", fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=6.5, loc="lower left")
    fig.tight_layout()
    fig.savefig(out / "modes.png")
    plt.close(fig)
    return [str(out / "modes.png")]


def _dense_words(d: dict | None) -> str:
    """The dense check in words."""
    if not d:
        return "not checked"
    if not d["losing"]:
        return "below the peer at every grid time"
    words = []
    if d["catch_up"]:
        words.append(f"the hybrid starts above the peer and is below it from "
                     f"{d['catch_up']:.3g} s on")
    elif d.get("never_below"):
        words.append("the hybrid is never below the peer")
    if d["crossover"]:
        words.append(f"the peer overtakes the hybrid at {d['crossover']:.3g} s")
    spans = ", ".join(f"{a:.3g}-{b:.3g} s" for a, b in d["losing"])
    return "; ".join(words + [f"not below in {spans}"])


def verdict_modes(data: dict) -> str:
    """The figure's sentence, from the stored numbers."""
    c = data["crossover"]
    parts = []
    for r in c["rungs"]:
        if r["hybrid_run"] is None:
            parts.append(f"{r['spp']} spp ({r['time']:.2f} s): path {r['path_error']:.2e}, "
                         f"no hybrid image yet")
            continue
        h = data["runs"][r["hybrid_run"]]
        oidn = (f", path + OIDN {r['path_oidn_error']:.2e} (x{r['ratio_path_oidn']:.2f}, "
                f"{r['vs_path_oidn']})" if r["path_oidn_error"] else ", no path + OIDN run")
        parts.append(f"{r['spp']} spp ({r['time']:.2f} s): path {r['path_error']:.2e}, best "
                     f"hybrid {r['hybrid_error']:.2e} ({h['label']}, {h['solve']}, "
                     f"{h['spp']} spp, {h['time']:.2f} s; x{r['ratio_path']:.2f}, "
                     f"{r['vs_path']}){oidn}")
    if c.get("no_crossover"):
        head = ("No crossover: at every path rung with a hybrid image, and on a dense grid of "
                "times from the first hybrid image to path's last rung, the best hybrid run is "
                "below path's error")
    elif c.get("no_crossover") is None:
        head = "Not tested: no hybrid run within path's ladder"
    else:
        lost = [str(r["spp"]) for r in c["rungs"] if r["vs_path"] == "loses"]
        head = ("Against path, its curve interpolated in log-log on a dense grid of times: "
                + _dense_words(c.get("dense_vs_path"))
                + (f"; the hybrid loses at path's {', '.join(lost)} spp rung(s)" if lost else ""))
    tail = ("Against path + OIDN, its curve interpolated in log-log on the same grid: "
            + _dense_words(c.get("dense_vs_path_oidn")))
    ref = data["reference"]
    reps = {k: max((len(r.get("times", [0])) for r in data["runs"] if r["kind"] == k),
                   default=0) for k in ("hybrid", "peer")}
    low = min((_err(r) for r in data["runs"] if r["kind"] == "hybrid"), default=None)
    caveat = ""
    if low and ref["relmse_noise"] > low:
        caveat = (f" (that is {ref['relmse_noise'] / low:.0f}x the lowest hybrid relMSE: the "
                  f"lowest errors are small differences of large numbers, uncertain)")
    return (f"{head}. {tail}. At each path rung's wall time (best run at or below it; ratio "
            f"peer / hybrid): " + "; ".join(parts) + f". Reference: path {ref['spp']} spp, its "
            f"own noise {ref['relmse_noise']:.2e} in relMSE (subtracted){caveat}. Machine: "
            f"{data['cpu_count']} CPUs shared, load average {data['load_average'][0]:.1f} at "
            f"the start, {data['load_average'][1]:.1f} at the end; the fastest of {reps['hybrid']} "
            f"timings per hybrid run, of {reps['peer']} per peer run.")


def plot(item: str, out_dir) -> dict:
    """The plot step: chart + verdict + the item's README.md and plot.json."""
    out = Path(out_dir)
    data = json.loads((out / "data.json").read_text())
    files = plot_modes(data, out)
    verdict = verdict_modes(data)
    lines = [f"# {title(item, data)}", "", verdict, ""]
    lines += [f"![{Path(f).stem}]({Path(f).name})" for f in files]
    cfg = data["config"]
    ladder = "; ".join(f"{m['direct']} g{m['gather']}: solves {', '.join(m['solves'])} at "
                       f"{', '.join(map(str, m['spp']))} spp" for m in cfg["modes"])
    lines += ["", f"Ladder: path and path + OIDN at {', '.join(map(str, cfg['path']))} spp; "
              f"the hybrid {ladder} (each render as it is and denoised; solves: "
              f"{json.dumps(cfg['solves'])}).", ""]
    lines += [f"Computed {data['created']} ({data['preset']} preset, "
              f"{data['seconds']:.0f} s); numbers in [data.json](data.json).", ""]
    (out / "README.md").write_text("\n".join(lines))
    info = {"verdict": verdict, "charts": [Path(f).name for f in files]}
    write_json(info, out / "plot.json")
    return info
