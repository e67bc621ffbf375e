"""A camera orbit around the scene, rendered from one solution (``discrad flythrough``).

The radiosity solution is view independent: once solved, any camera can be rendered without a new
solve.  A flythrough makes that visible: the first sensor's camera is turned about a vertical axis
through the centre of the scene's bounding box, ``360 / frames`` degrees per frame, at a constant
distance from the centre and always looking at it, and every frame is rendered from the same
solution directory.

The camera math is plain NumPy on 4x4 ``to_world`` matrices in Mitsuba's convention (columns:
camera x ("left"), up, viewing direction, position; see :func:`look_at`); :func:`render_orbit`
renders the frames.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..errors import DiscradError, ParameterError

AXES = ("up", "y")


def camera_frame(to_world) -> dict:
    """Position, viewing direction and up vector of a camera ``to_world`` (4x4).

    Mitsuba's cameras look along their local +z with local +y up, so the direction is the third
    column of the matrix, the up vector the second and the position the fourth (directions are
    normalised; the matrix may carry a scale).
    """
    M = np.asarray(to_world, dtype=np.float64).reshape(4, 4)
    up = M[:3, 1] / np.linalg.norm(M[:3, 1])
    forward = M[:3, 2] / np.linalg.norm(M[:3, 2])
    return {"origin": M[:3, 3].copy(), "forward": forward, "up": up}


def look_at(origin, target, up) -> np.ndarray:
    """The 4x4 ``to_world`` of a camera at ``origin`` looking at ``target``, as Mitsuba's
    ``Transform4f.look_at``: columns ``left = up x dir``, ``up' = dir x left``, ``dir``,
    ``origin``.

    Raises
    ------
    DiscradError
        ``origin == target``, or ``up`` parallel to the viewing direction.
    """
    origin = np.asarray(origin, dtype=np.float64)
    d = np.asarray(target, dtype=np.float64) - origin
    n = np.linalg.norm(d)
    if n < 1e-12:
        raise DiscradError("look_at: the camera position and the target coincide")
    d /= n
    left = np.cross(np.asarray(up, dtype=np.float64), d)
    ln = np.linalg.norm(left)
    if ln < 1e-9:
        raise DiscradError("look_at: the up vector is parallel to the viewing direction")
    left /= ln
    new_up = np.cross(d, left)
    M = np.eye(4)
    M[:3, 0], M[:3, 1], M[:3, 2], M[:3, 3] = left, new_up, d, origin
    return M


def rotation(axis, angle: float) -> np.ndarray:
    """3x3 rotation by ``angle`` radians about the unit vector ``axis`` (Rodrigues' formula;
    counter-clockwise seen from the tip of the axis)."""
    k = np.asarray(axis, dtype=np.float64)
    k = k / np.linalg.norm(k)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def orbit_axis(to_world, axis: str = "up") -> np.ndarray:
    """The orbit's axis direction: the camera's up vector (``"up"``) or world +y (``"y"``)."""
    if axis == "up":
        return camera_frame(to_world)["up"]
    if axis == "y":
        return np.array([0.0, 1.0, 0.0])
    raise ParameterError("axis", axis, f"{axis!r} is not allowed; allowed: {', '.join(AXES)}")


def orbit_poses(to_world, centre, frames: int, axis: str = "up",
                distance: float | None = None) -> list[np.ndarray]:
    """``frames`` camera matrices on a circle about the vertical axis through ``centre``.

    Frame ``k`` is the camera position turned by ``k * 360 / frames`` degrees about the axis
    (:func:`orbit_axis`) through ``centre``, looking at ``centre`` with the axis as up vector.
    The distance to the centre is the camera's own (or ``distance``, measured along the line from
    the centre to the camera; the camera's height along the axis is scaled with it).  A camera
    that sits at the centre (distance 0) turns on the spot instead: its viewing direction is
    rotated.

    Raises
    ------
    DiscradError
        ``frames < 1``, a negative distance, or a camera looking along the axis.
    """
    if frames < 1:
        raise ParameterError("frames", frames, f"must be >= 1, got {frames}")
    if distance is not None and distance < 0:
        raise ParameterError("distance", distance, f"must be >= 0, got {distance}")
    cam = camera_frame(to_world)
    c = np.asarray(centre, dtype=np.float64)
    k = orbit_axis(to_world, axis)
    offset = cam["origin"] - c
    r = np.linalg.norm(offset)
    if distance is not None:
        if r < 1e-9:  # no direction to move along: step back along the viewing direction
            offset = -cam["forward"] * distance
        else:
            offset = offset * (distance / r)
        r = float(distance)
    poses = []
    for i in range(frames):
        R = rotation(k, 2.0 * np.pi * i / frames)
        if r < 1e-9:
            o = c
            target = c + R @ cam["forward"]
        else:
            o = c + R @ offset
            target = c
        poses.append(look_at(o, target, k))
    return poses


def make_sensor_at(mi_scene, to_world, res=None, spp: int = 16, seed: int = 0):
    """A sensor like the scene's first one (its type, parameters and film, the film size
    unless ``res``; see :func:`.images.make_sensor`), placed at ``to_world`` (4x4)."""
    from .images import make_sensor

    return make_sensor(mi_scene, res, spp, seed, to_world=to_world)


def camera_scale(to_world) -> np.ndarray:
    """The 4x4 scale that ``to_world`` applies in the camera's own frame (its column norms,
    the first negative for a mirroring matrix), identity when it has none.

    An orthographic camera's ``to_world`` scale is its extent: the orbit's ``look_at`` poses
    are multiplied by it so that the frames show what the camera shows.
    """
    M = np.asarray(to_world, dtype=np.float64).reshape(4, 4)
    s = np.linalg.norm(M[:3, :3], axis=0)
    if np.linalg.det(M[:3, :3]) < 0:
        s[0] = -s[0]
    if np.allclose(s, 1.0, rtol=0.0, atol=1e-6):
        return np.eye(4)
    return np.diag([*s, 1.0])


def render_orbit(scene_model, sol_dir, out_dir, frames: int = 30, kind: str = "discrad",
                 spp: int = 4, res=None, axis: str = "up", distance: float | None = None,
                 seed: int = 0, exr: bool = False, facets: bool = False,
                 progress=None, direct: str | None = None, gather: int | None = None) -> dict:
    """Render an orbit of ``frames`` frames from one solution; writes ``frame_000.png``, ...

    The solution is bound once (:func:`.binding.substitute`); each frame only builds a sensor
    and renders, so the per-frame time is the render alone (the first frame also pays the
    kernel's JIT compilation).  ``progress(i, seconds)`` is called after each frame.
    ``direct`` and ``gather``: the hybrid's (:func:`.images.render_solution`), None: its
    defaults.

    Returns the ``discrad flythrough --json`` object: frames, resolution, spp, integrator,
    ``seconds_per_frame`` (list), ``mean_seconds_per_frame``, the same without the first frame,
    the orbit (centre, axis, distance) and the files.
    """
    from PIL import Image

    from ..solution.binding import substitute
    from .images import (
        check_indirect,
        gather_cutoff,
        integrator_dict,
        render_image,
        tonemap,
        write_images,
    )

    if spp < 1:
        raise ParameterError("spp", spp, f"must be >= 1, got {spp}")
    src = scene_model.mi_scene
    sensors = src.sensors()
    if not sensors:
        raise DiscradError("the scene has no sensor (camera) to start the orbit from")
    to_world = np.array(sensors[0].world_transform().matrix, dtype=np.float64).reshape(4, 4)
    centre = scene_model.bbox.mean(0)
    poses = orbit_poses(to_world, centre, frames, axis, distance)
    scale = camera_scale(to_world)
    t0 = time.perf_counter()
    hybrid = kind == "discrad"
    integ = integrator_dict(kind, facets, direct=direct if hybrid else None,
                            gather=gather if hybrid else None)
    if hybrid and (direct == "render" or gather):
        from ..solution.format import as_solution

        sol_dir = as_solution(sol_dir, scene=scene_model)
        check_indirect(sol_dir, "direct" if direct == "render" else "gather")
        if gather:
            integ["gather_min_distance"] = gather_cutoff(sol_dir)
    scene = substitute(scene_model, sol_dir)
    load = time.perf_counter() - t0
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    seconds, files, means = [], [], []
    resolution = None
    for i, M in enumerate(poses):
        sensor = make_sensor_at(src, M @ scale, res, spp, seed)
        img, secs = render_image(scene, integ, sensor, spp, seed)
        seconds.append(secs)
        means.append(img.reshape(-1, 3).mean(0).tolist())
        resolution = [int(img.shape[1]), int(img.shape[0])]
        name = out / f"frame_{i:03d}.png"
        if exr:
            write_images(img, name.with_suffix(".exr"))
        else:
            Image.fromarray(tonemap(img)).save(name)
        files.append(str(name))
        if progress:
            progress(i, secs)
    warm = seconds[1:] or seconds
    return {
        "frames": len(poses), "resolution": resolution, "spp": spp, "integrator": kind,
        "seconds_per_frame": seconds, "mean_seconds_per_frame": float(np.mean(seconds)),
        "mean_seconds_per_frame_warm": float(np.mean(warm)), "seconds_load": load,
        "orbit": {"centre": centre.tolist(), "axis": orbit_axis(to_world, axis).tolist(),
                  "distance": float(np.linalg.norm(poses[0][:3, 3] - centre)),
                  "degrees_per_frame": 360.0 / len(poses)},
        "frame_means": means, "files": files, "output": str(out),
    }
