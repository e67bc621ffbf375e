r"""Quality levels (no more model than the scene needs) and the solve's own error estimate.

**Levels** (:func:`choose_params`).  A level fixes a voxel count along the longest side of the
scene's bounding box, the discrete-sphere radius ``R`` and the direct-light samples per element
(:data:`LEVELS`); the scene then refines the voxel where a feature that matters is smaller:

* every *area emitter* (a shape that emits) is at least :data:`EMITTER_VOXELS` voxels across
  (its size ``sqrt(area)``): a light a few voxels wide is voxelised coarsely, and so are the
  surfaces that hold or shade it (``reports/stability-sub-voxel/``: the room's lampshade around
  a 9 cm lamp is 1.17x path's brightness with 25 cm voxels, 1.02x with 6.2 cm);
* the refinement is bounded at :data:`MAX_REFINE` x the level's voxel count, and the voxel is
  coarsened again until the solve's memory estimate (:func:`.pipeline.estimate_bytes`) fits
  ``max_memory``.

The direct samples and the photons are not refined per scene: the shot direct light of the
Cornell box is within 0.3% of path's one-bounce ``shape_radiance`` per shape at 64 samples
(resolutions 48 and 96, 2^20 reference samples per shape, with its 0.05-0.3% standard error),
far below the indirect error; the photons stay automatic (:func:`.caustics.auto_photons`: 64 per
element, so they follow the chosen voxel).

``default`` is today's default solve on a scene without small lights (the Cornell box: 64, R 5,
the default direct samples), and no flag at all is exactly :class:`.pipeline.Params`'s defaults;
``draft`` takes a quarter of the direct samples.

**Error estimate** (:func:`error_estimate`).  The solve is repeated at half the voxel count, with
the discrete directions turned by a random rotation (``Params.rotation``) and another direct-light
seed, and the estimate of the finer solve's relative error is, per shape and channel,

.. math::  \hat e = \left| \bar L_{N/2,\,\mathcal R\Omega} / \bar L_N - 1 \right|

(``bar L``: the shape's area-mean outgoing radiance).  If the error fell like the voxel size
(first order), the coarse solve's error would be twice the fine one's and ``hat e`` would be
exactly the fine solve's error; the rotation adds the error of the direction set's alignment
with the scene (on the Cornell box at resolution 48 a rotation moves the ceiling by 0.5%, more
than raising R from 6 to 9), the other seed the direct light's noise.  The reported number is the
largest ``hat e`` over the shapes and channels that are lit (a channel under 1e-3 of the
brightest non-emitting shape's mean is left out: a relative error of nothing says nothing).
Cost: one solve with 1/4 of the elements, measured 0.2-0.35x of the solve (``cost`` in the
estimate's dict).  ``reports/figure-error-estimate/`` checks it against the true error versus
path on the bundled scenes (2^21 samples per shape): within a factor 2 in 6 of 9 runs (x0.56 to
x1.92) with the R 5 default, the direct light's digital shifts, the lines' crease guard
(:mod:`..transport.lines`) and the 98 orientation bins (:mod:`..voxels.voxelize`).  The misses:
the Cornell box at draft overstates (x2.92: its 16-voxel solve is far from the asymptotic
range), the textured room at default overstates (x2.16; x1.83 before the crease guard), and the
room at default understates (x0.46: its table-top's error comes from the light inside the
lampshade, which fell little with the resolution, -3.05 / -2.06 / -2.65 / -1.88% at 51 / 64 /
102 / 160 voxels with 26 bins, so two resolutions agree on it).  Before R 5 and the
shifts: 8 of 9 (x0.57 to x1.94, the miss the Cornell box at default, x2.07); it was 6 of 9,
with x4.0 and x3.8 on the textured room, until the caustic photons were taken over the footprint
disc (:mod:`.caustics`): its metal
ball's photons had made hot sliver elements, its ceiling 7.9% too bright at 16 voxels.  On
scenes written outside the project: Mitsuba's ``cornell_box()`` x0.93 (draft) and x1.07
(default); before R 5 and the shifts, a room lit through a window pane x0.95 and x0.43 (its
error does not fall between 32 and 64 voxels: 4.2%, 4.7%) and a projector room x1.08 and
x3.79.  Also tried and not kept: a coarse solve at ``N/1.5`` or ``N/sqrt 2`` (the difference
over the ratio less one; the Cornell box at draft x4.7 / x6.1) and the mean of two or three
rotated coarse solves (x3.1-3.2 there, x0.17-0.18 on the room at default: the rotations agree
within 0.2%, the misses are not the directions' noise).

Richardson's estimate with an observed order (a third solve at ``N/4``, ``hat e`` divided by
``2^p - 1``, ``p`` from the two differences, kept in [1, 2]) was tried and not kept.  With one
order for the whole scene (over the channels that converge from one side) it scored 7 of 9
before the caustic fix, but put ``cornell_box()`` at draft at x0.27 (order 2 from its walls,
while its largest difference, the small box, converges at order 1).  With each channel's own
order it matched the first-order estimate on every bundled run after the caustic fix (the
largest difference of each run had order 1) and put the window room at draft at x0.34 (its
8-voxel solve is 85% off, far from the asymptotic range, yet moves the same way): it can only
lower the estimate, and where it did, it was wrong.

**Target error** (:func:`solve_to_target`): from the ``draft`` level up, the voxel count is
doubled (R raised with it as from draft to high: both R 4 since issue 14, so it stays) until
the estimate falls below the target, at most :data:`TARGET_STEPS` solves; the last solve is
returned with what was tried.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from ..errors import ParameterError
from ..scene.model import SceneModel
from .direct import DEFAULT_DIRECT_SAMPLES
from .pipeline import DEFAULT_SPHERE_RADIUS, Params, Result, estimate_bytes, solve_scene


@dataclass(frozen=True)
class Level:
    """What a quality level fixes: voxels along the longest side, R, and the direct samples
    as a fraction of :data:`.direct.DEFAULT_DIRECT_SAMPLES`."""

    resolution: int
    sphere_radius: float
    direct_share: float

    @property
    def direct_samples(self) -> int:
        return max(1, round(self.direct_share * DEFAULT_DIRECT_SAMPLES))


#: the quality levels, coarsest first (``discrad solve --quality``).  ``high``: at 192 voxels
#: the voxel, not the direction count, bounds the error (Fibonacci nodes, rim facets, the
#: footprint's radius still 2; largest shape error against 2^20-sample path shape references,
#: Mitsuba's ``cornell_box()`` / the bundled Cornell box): 128 and R 6 0.60% / 0.37%, 160 and
#: R 6 0.54%, 192 and R 4 0.44% / 0.31%, 192 and R 6 0.44%, 224 and R 4 0.47%.  With the
#: 1-voxel footprint, 192 and R 4: 0.32% / 0.26% (2^22 / 2^21 samples), solved in 9.5 s where
#: path's 1024-spp 256x256 image took 21.9 s (one run, quiet machine).
LEVELS = {
    "draft": Level(32, 4.0, 0.25),
    "default": Level(64, DEFAULT_SPHERE_RADIUS, 1.0),
    "high": Level(192, 4.0, 1.0),
}
QUALITIES = tuple(LEVELS)
#: an area emitter is at least this many voxels across (its sqrt(area))
EMITTER_VOXELS = 4.0
#: the scene refines the level's voxel count at most by this factor
MAX_REFINE = 2.0
#: channels darker than this fraction of the brightest lit shape are left out of the estimate
DARK = 1e-3
#: at most this many solves (each with its estimate) for ``--target-error``
TARGET_STEPS = 4
#: ``--target-error`` never asks for more voxels along the longest side than this
MAX_TARGET_RESOLUTION = 256


def scene_features(model: SceneModel) -> dict:
    """What :func:`choose_params` reads of a scene: its longest side and its area emitters'
    sizes (``sqrt(area)``, metres)."""
    lo, hi = np.asarray(model.bbox[0], float), np.asarray(model.bbox[1], float)
    emitters = {s.id: math.sqrt(s.area) for s in model.shapes if s.emitting and s.area > 0}
    return {"longest_side": float(np.max(hi - lo)), "emitter_sizes": emitters,
            "smallest_emitter": min(emitters.values()) if emitters else None}


def choose_params(model: SceneModel, quality: str, base: Params | None = None) -> Params:
    """The solve parameters of ``quality`` for ``model`` (every other field from ``base``).

    Raises
    ------
    ParameterError
        ``quality`` is not one of :data:`QUALITIES`.
    """
    if quality not in LEVELS:
        raise ParameterError("quality", quality, f"{quality!r} is not allowed; allowed: "
                             f"{', '.join(QUALITIES)}")
    lv, base = LEVELS[quality], base or Params()
    f = scene_features(model)
    n = lv.resolution
    if f["smallest_emitter"]:
        n_light = math.ceil(EMITTER_VOXELS * f["longest_side"] / f["smallest_emitter"])
        n = int(min(max(n, n_light), MAX_REFINE * lv.resolution))
    p = replace(base, resolution=n, voxel_size=None, sphere_radius=lv.sphere_radius,
                direct_samples=lv.direct_samples)
    while n > 8 and estimate_bytes(model, p) > p.max_memory:
        n = int(n / 1.25)
        p = replace(p, resolution=n)
    return p


def shape_means(result: Result) -> dict[str, np.ndarray]:
    """``{shape id: (3,) area-mean outgoing radiance of its front side}``."""
    return {s["id"]: np.asarray(s["mean_radiance"], float) for s in result.shape_means()}


def relative_differences(got: dict, want: dict, emitting=()) -> dict[str, list]:
    """``|got / want - 1|`` per shape and channel, None where ``want`` is dark (under
    :data:`DARK` of the brightest non-emitting shape's channel mean) or either is missing."""
    lit = [np.max(v) for k, v in want.items() if k not in emitting]
    floor = DARK * (max(lit) if lit else 1.0)
    out = {}
    for sid, w in want.items():
        g = got.get(sid)
        out[sid] = [None if g is None or not w[c] > floor else abs(float(g[c] / w[c] - 1))
                    for c in range(3)]
    return out


def largest(per_shape: dict[str, list]) -> dict:
    """The largest value of :func:`relative_differences`: ``{value, shape, channel}``."""
    best = {"value": 0.0, "shape": None, "channel": None}
    for sid, row in per_shape.items():
        for c, v in enumerate(row):
            if v is not None and v > best["value"]:
                best = {"value": v, "shape": sid, "channel": "RGB"[c]}
    return best


def coarse_params(params: Params, resolution: int) -> Params:
    """The estimate's second solve: half the voxel count, rotated directions, another seed."""
    return replace(params, resolution=max(4, resolution // 2), voxel_size=None,
                   rotation=params.rotation + 1, seed=params.seed + 1)


def error_estimate(model: SceneModel, result: Result, progress=None) -> dict:
    """The estimated relative error of ``result`` per shape and channel (see the module
    docstring): ``{max, shape, channel, per_shape, coarse_resolution, seconds, cost, method}``.
    """
    t = time.perf_counter()
    coarse = solve_scene(model, coarse_params(result.params, result.elements.grid.resolution),
                         progress=progress)
    seconds = time.perf_counter() - t
    emitting = {s.id for s in model.shapes if s.emitting}
    per = relative_differences(shape_means(coarse), shape_means(result), emitting)
    worst = largest(per)
    total = result.seconds.get("total") or float("nan")
    return {"max": worst["value"], "shape": worst["shape"], "channel": worst["channel"],
            "per_shape": per, "coarse_resolution": coarse.elements.grid.resolution,
            "coarse_elements": len(coarse.elements), "seconds": seconds,
            "cost": seconds / total,
            "method": "relative difference to a solve at half the resolution with rotated "
                      "directions"}


def solve_with_estimate(model: SceneModel, params: Params, progress=None) -> Result:
    """:func:`.pipeline.solve_scene` and :func:`error_estimate`; the estimate in
    ``result.error_estimate``."""
    result = solve_scene(model, params, progress=progress)
    result.error_estimate = error_estimate(model, result, progress=progress)
    return result


def check_target(target: float) -> None:
    """Raise :class:`ParameterError` unless ``target`` is a relative error in (0, 1)."""
    if not 0 < target < 1:
        raise ParameterError("target_error", target,
                             f"must be a relative error in (0, 1), e.g. 0.01, got {target}")


def solve_to_target(model: SceneModel, target: float, base: Params | None = None,
                    progress=None, log=None) -> Result:
    """Raise the level until the error estimate is below ``target`` (see the module
    docstring); ``result.target`` says what was tried.

    Raises
    ------
    ParameterError
        ``target`` is not a number in (0, 1).
    """
    check_target(target)
    p = choose_params(model, "draft", base)
    R_step = (LEVELS["high"].sphere_radius / LEVELS["draft"].sphere_radius) ** 0.5
    tried, result = [], None
    for _ in range(TARGET_STEPS):
        result = solve_with_estimate(model, p, progress)
        e = result.error_estimate
        tried.append({"resolution": result.elements.grid.resolution,
                      "sphere_radius": p.sphere_radius, "elements": len(result.elements),
                      "estimate": e["max"], "seconds": result.seconds["total"] + e["seconds"]})
        if log:
            log(tried[-1])
        n = 2 * result.elements.grid.resolution
        if e["max"] <= target or n > MAX_TARGET_RESOLUTION:
            break
        bigger = replace(p, resolution=n, sphere_radius=min(p.sphere_radius * R_step,
                                                            LEVELS["high"].sphere_radius),
                         direct_samples=LEVELS["default"].direct_samples)
        if estimate_bytes(model, bigger) > bigger.max_memory:
            break
        p = bigger
    result.target = {"target_error": target, "reached": tried[-1]["estimate"] <= target,
                     "tried": tried}
    return result
