"""The solve pipeline, end to end: scene -> elements -> transport -> direct light -> L.

One function, :func:`solve_scene`, used by the CLI, the reports and the tests.  Each stage is a
plain function of the previous one's arrays (see the README's architecture section).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import DiscradError, ParameterError
from ..scene.model import SceneModel, load_scene
from ..transport import METHODS, Transport
from ..transport import directions as dirs
from ..transport.footprint import DEFAULT_FOOTPRINT, widen
from ..voxels.voxelize import DEFAULT_RESOLUTION, Elements, Grid, estimate_memory, voxelize
from .caustics import (
    SPECULAR_MODES,
    CausticPhotons,
    auto_photons,
    caustic_photons,
    disc_density,
    has_specular,
)
from .direct import DEFAULT_DIRECT_SAMPLES, DIRECT_MODES, direct_incident, environment_radiance
from .sweeps import DEFAULT_MAX_ITERATIONS, DEFAULT_TOL, SOLVERS, Solve, solve

#: R of the discrete sphere (486 Fibonacci directions).  Issue 14: R 5 in place of 6 (678), the
#: line set-up and the sweeps ~30% cheaper, the error the same within its noise: the largest
#: shape error against 2^21-sample path references at the default level (R 5 / R 6): the
#: Cornell box 0.56% / 0.53%, Mitsuba's ``cornell_box()`` 0.86 / 0.85, the room 2.65 / 2.52,
#: the textured room 0.49 / 0.50, the spot stage 3.78 / 3.82, a window-lit room 4.82 / 4.72, a
#: projector room 0.69 / 0.78 (R 4: 0.62, 0.98, 2.41, 0.49, 3.70, 4.85, 0.55).  The default
#: image (128 spp, 128x128, two seeds, 2048-spp references): the Cornell box relMSE 1.210e-4 /
#: 1.202e-4, the room 5.5-5.7e-4 / 4.7-5.3e-4.
DEFAULT_SPHERE_RADIUS = 5.0
#: the direction set (:func:`..transport.directions.discrete_sphere`): Fibonacci nodes, the
#: surfel set's count without its axis bias.  Measured against the surfel nodes at the default
#: resolution and R, before the rim facets and the 1-voxel footprint (2^20-sample path shape
#: references; images: ``discrad render``'s defaults,
#: 128 spp, 2^27-sample references): Mitsuba's ``cornell_box()`` largest shape error 2.61% ->
#: 1.80%, the bundled Cornell box 2.26% -> 1.69%, the room's image relMSE 3.04e-4 -> 2.61e-4,
#: the Cornell box's image 6.46e-5 -> 6.55e-5 (level); the courtyard's tree trunk 5.8% -> 7.1%;
#: the other bundled scenes' largest shape errors within 0.15% of each other.
DEFAULT_NODES = "fibonacci"
DEFAULT_MAX_MEMORY = 8 << 30

#: The non-area Mitsuba emitters the solver takes (class name -> plugin name): the direct light
#: of each comes from Mitsuba's emitter sampling (:mod:`.direct`), the environments' also from
#: the discrete directions that leave the scene (``direct="discrete"``).
EMITTERS = {
    "PointLight": "point", "SpotLight": "spot", "Projector": "projector",
    "DirectionalEmitter": "directional", "ConstantBackgroundEmitter": "constant",
    "EnvironmentMapEmitter": "envmap", "SunskyEmitter": "sunsky",
    "TimedSunskyEmitter": "timed_sunsky",
}


@dataclass
class Params:
    """Everything that defines a solve (stored in the solution manifest)."""

    method: str = "lines"
    solver: str = "jacobi"
    resolution: int | None = DEFAULT_RESOLUTION
    voxel_size: float | None = None
    sphere_radius: float = DEFAULT_SPHERE_RADIUS
    nodes: str = DEFAULT_NODES
    tol: float = DEFAULT_TOL
    max_iterations: int = DEFAULT_MAX_ITERATIONS
    direct: str = "shoot"
    direct_samples: int = DEFAULT_DIRECT_SAMPLES
    line_spacing: float = 1.0
    footprint: float = DEFAULT_FOOTPRINT
    max_memory: int = DEFAULT_MAX_MEMORY
    seed: int = 0
    #: ``on``: light through or off delta/null surfaces by photons (:mod:`.caustics`), added
    #: to the direct light; ``off``: those surfaces are black and opaque to the radiosity
    specular: str = "on"
    #: photons shot when ``specular="on"`` (0: :func:`.caustics.auto_photons`)
    photons: int = 0
    #: seed of a uniformly random rotation of the discrete directions (0: none, the lattice
    #: axes); :mod:`.quality`'s error estimate solves once more with a rotated set
    rotation: int = 0

    def check(self) -> None:
        def bad(key, value, allowed):
            raise ParameterError(key, value, f"{value!r} is not allowed; "
                                 f"allowed: {', '.join(allowed)}")

        if self.method not in METHODS:
            bad("method", self.method, METHODS)
        if self.solver not in SOLVERS:
            bad("solver", self.solver, SOLVERS)
        if self.direct not in DIRECT_MODES:
            bad("direct", self.direct, DIRECT_MODES)
        if self.nodes not in dirs.NODES:
            bad("nodes", self.nodes, dirs.NODES)
        if self.sphere_radius < 1:
            raise ParameterError("sphere_radius", self.sphere_radius,
                                 f"must be >= 1, got {self.sphere_radius}")
        if not self.footprint >= 0:
            raise ParameterError("footprint", self.footprint, f"must be >= 0 (voxel sizes; "
                                 f"0: off), got {self.footprint}")
        if self.line_spacing <= 0:
            raise ParameterError("line_spacing", self.line_spacing,
                                 f"must be > 0, got {self.line_spacing}")
        if self.specular not in SPECULAR_MODES:
            bad("specular", self.specular, SPECULAR_MODES)
        if not (isinstance(self.photons, (int, np.integer)) and self.photons >= 0):
            raise ParameterError("photons", self.photons,
                                 f"must be an integer >= 0 (0: auto), got {self.photons}")


@dataclass
class Result:
    """A solved scene: elements, transport, radiance and timings."""

    scene: SceneModel
    params: Params
    elements: Elements
    transport: Transport
    solve: Solve
    D: np.ndarray | None
    seconds: dict = field(default_factory=dict)
    H: np.ndarray | None = None  # direct incident radiance (irradiance / pi), shoot mode
    #: A constant environment radiance gathered by ``transport.env`` on top of
    #: ``transport.env_L`` (zero from :func:`solve_scene`: its environment is in ``env_L``).
    L_env: np.ndarray = field(default_factory=lambda: np.zeros(3))
    #: photon counts of :func:`.caustics.caustic_incident` (``photons``, ``deposited``, ...)
    caustic_stats: dict | None = None
    #: caustic incident radiance (irradiance / pi through or off specular surfaces,
    #: :mod:`.caustics`), None with ``specular="off"`` or without specular surfaces
    H_caustic: np.ndarray | None = None
    #: the deposited photons behind ``H_caustic`` (at most ``caustics.MAX_STORED_PHOTONS``),
    #: for the display's caustic map (:mod:`..display.caustic_map`)
    caustic_photons: CausticPhotons | None = None
    #: :func:`.quality.error_estimate` (estimated relative error per shape), when asked for
    error_estimate: dict | None = None
    #: ``(L, transport, T.gather(L - E))`` once computed (:meth:`_reflected`)
    _reflected_cache: tuple | None = field(default=None, repr=False, compare=False)

    def _reflected(self) -> np.ndarray:
        """``T.gather(L - E)``, the reflected light gathered (footprint included), (n, 3):
        computed once for the current ``L`` and transport (:attr:`Lin` and :attr:`Lin_ind`
        share it; the display asks for both several times)."""
        c = self._reflected_cache
        if c is None or c[0] is not self.solve.L or c[1] is not self.transport:
            c = (self.solve.L, self.transport,
                 self.transport.gather(self.solve.L - self.elements.E))
            self._reflected_cache = c
        return c[2]

    @property
    def L(self) -> np.ndarray:
        return self.solve.L

    @property
    def Lin(self) -> np.ndarray:
        """Cosine-weighted mean incident radiance per element (irradiance / pi), (n, 3).

        ``L = E + rho * Lin``; the integrators multiply it by the BSDF's diffuse weight.
        """
        T = self.transport
        Hc = 0.0 if self.H_caustic is None else self.H_caustic
        if self.H is not None:
            return self._reflected() + self.H + Hc
        return T.gather(self.L) + T.environment(self.L_env) + Hc

    @property
    def Lin_ind(self) -> np.ndarray:
        """The *indirect* part of :attr:`Lin`, (n, 3): light that left a surface by reflection,
        ``T.gather(L - E)`` (footprint included), without emitters and environment.

        The same in both ``direct`` modes: with ``shoot`` it is ``Lin - H``; with ``discrete``
        the direct part is the gathered emission and environment (``Lin - Lin_ind``), whose
        discrete-direction error is still in ``L`` and so in this one's first bounce.  The
        hybrid's ``direct=render`` adds the direct light by emitter sampling per pixel.
        The caustic part ``H_caustic`` is in it too: emitter sampling with shadow rays cannot
        find light through or off specular surfaces.
        """
        ind = self._reflected()
        return ind.copy() if self.H_caustic is None else ind + self.H_caustic

    @property
    def Lin_spec(self) -> np.ndarray:
        """The part of :attr:`Lin_ind` that arrives through specular chains, (n, 3): the
        specular links' reflected light (``F S (L - E)``) and the caustic photons'
        ``H_caustic``.  A final gather, whose rays cannot follow those chains to the light,
        takes it as it is and gathers the rest."""
        spec = self.transport.gather_links(self.L - self.elements.E)
        return spec if self.H_caustic is None else spec + self.H_caustic

    def shape_means(self) -> list[dict]:
        """Area-weighted mean outgoing radiance of each shape's front side."""
        m = self.elements.shape_mean(self.L, side=0)
        a = self.elements.shape_area(side=0)
        return [{"id": sid, "area": float(a[i]), "mean_radiance": m[i].tolist()}
                for i, sid in enumerate(self.elements.shape_ids)]

    def memory_bytes(self) -> int:
        return self.elements.memory_bytes() + self.transport.memory_bytes()

    def summary(self) -> dict:
        """The ``discrad solve --json`` object."""
        p = self.params
        return {
            "method": p.method, "solver": p.solver, "resolution": self.elements.grid.resolution,
            "voxel_size": self.elements.grid.h, "elements": len(self.elements),
            "directions": self.transport.directions, "sphere_radius": p.sphere_radius,
            "nodes": p.nodes, "direct": p.direct, "iterations": self.solve.iterations,
            "converged": self.solve.converged, "residual": self.solve.residual,
            "residuals": self.solve.residuals, "seconds": self.seconds,
            "memory_bytes": self.memory_bytes(), "transport": self.transport.stats,
            "updates_per_second": (self.transport.pairs / np.mean(self.solve.sweep_seconds)
                                   if self.solve.sweep_seconds else None),
            "shapes": self.shape_means(), "scene_hash": self.scene.hash(),
            "emitter_ids": [sh.id for sh in self.scene.shapes if sh.emitting],
            "specular": p.specular, "caustics": self.caustic_stats,
            "error_estimate": self.error_estimate,
        }


def estimate_bytes(scene: SceneModel, params: Params) -> int:
    """Memory the solve will need, estimated before anything is allocated."""
    grid = Grid.around(scene.bbox, params.resolution, params.voxel_size)
    area = sum(s.area for s in scene.shapes if s.material != "none")
    area += sum(s.area for s in scene.shapes if s.two_sided)
    n_el = 1.3 * area / grid.h**2
    D = dirs.direction_count(params.sphere_radius) * (1.0 if params.nodes == "voxel" else 1.9)
    # one gathered sample per element per antipodal pair (x ~1.5 for multiple lines), 24 bytes
    # each in flight (bounded by batching at 2e7) + the assembled sparse matrix (~12 bytes/nnz)
    samples = n_el * D / 2 * 1.5
    nnz = min(samples, n_el * n_el)
    return int(estimate_memory(scene, grid) + min(samples, 2e7) * 48 + nnz * 24 + n_el * 400)


def solve_scene(scene, params: Params | None = None, progress=None, **scene_params) -> Result:
    """Solve a scene (path, bundled name, dict, or SceneModel) with ``params``.

    ``progress`` is an optional object with ``stage(name, total)`` and ``advance(n=1, **info)``
    methods (the CLI passes a rich progress display).
    """
    params = params or Params()
    params.check()
    seconds: dict = {}
    t = time.perf_counter()
    model = scene if isinstance(scene, SceneModel) else load_scene(scene, **scene_params)
    seconds["load"] = time.perf_counter() - t

    need = estimate_bytes(model, params)
    if need > params.max_memory:
        raise ParameterError("max_memory", params.max_memory, template=(
            f"this solve needs about {need / 2**30:.1f} GiB (estimate), more than {{max_memory}} "
            f"{params.max_memory / 2**30:.1f} GiB: lower {{resolution}} or {{sphere_radius}}, or "
            f"raise {{max_memory}}"))
    check_emitters(model, params.direct)

    if progress:
        progress.stage("voxelise", 1)
    t = time.perf_counter()
    els = voxelize(model, params.resolution, params.voxel_size)
    seconds["voxelise"] = time.perf_counter() - t
    if progress:
        progress.advance(1)

    env = None
    if params.direct == "discrete" and model.mi_scene.environment() is not None:
        def env(d):
            return environment_radiance(model.mi_scene, d)
    T = _transport(els, params, progress, seconds, env)
    T = _specular_links(model, els, T, params, progress, seconds)

    D = H = None
    L_env = np.zeros(3)  # the environment, if any, is in T.env_L (discrete) or in D (shoot)
    if params.direct == "shoot":
        if progress:
            progress.stage("direct light", 1)
        t = time.perf_counter()
        H = direct_incident(model.mi_scene, els, params.direct_samples, seed=params.seed,
                            shapes=[s.mi_shape for s in model.shapes])
        D = els.rho * H
        seconds["direct"] = time.perf_counter() - t
        if progress:
            progress.advance(1)
    H_c, c_stats, photons = _caustics(model, els, T, params, progress, seconds)
    E_solve = els.E
    if H_c is not None:  # the caustic light is direct light: it bounces
        if D is not None:
            D = D + els.rho * H_c
        else:  # discrete: the gathered emission stays; the caustic's reflection joins E
            E_solve = els.E + els.rho * H_c

    if progress:
        progress.stage(f"solve ({params.solver})", params.max_iterations)
    t = time.perf_counter()
    S = solve(T, els.rho, E_solve, solver=params.solver, tol=params.tol,
              max_iterations=params.max_iterations, L_env=L_env, D=D,
              progress=(lambda it, r: progress.advance(1, residual=r)) if progress else None)
    seconds["solve"] = time.perf_counter() - t
    seconds["total"] = sum(seconds.values())
    return Result(model, params, els, T, S, D, seconds, H, L_env, c_stats, H_c, photons)


def _caustics(model: SceneModel, els: Elements, T: Transport, params: Params, progress,
              seconds: dict):
    """``(H_caustic, stats, photons)`` of :func:`.caustics.caustic_photons`, ``(None, None,
    None)`` with ``specular="off"`` or no delta/null surface; its time goes to
    ``seconds["caustics"]``.

    With the transport's specular links (``T.S``: reflected light through specular chains)
    the photons carry the emitters' light only (``indirect=False``: paths ``L S+ D``); without
    them they go on from diffuse hits too (``L (D|S)* D S+ D``), so that nothing is counted
    twice and nothing is lost.

    With ``direct="discrete"`` and links, the links gather the emitters too (``S L``, as the
    discrete directions gather ``A L``): no photons.  Without links (a scene whose only
    see-through surfaces are ``null``), both ``direct`` modes take them.

    With a receiver footprint (``T.F``) the photons' irradiance is estimated over each
    element's footprint disc, ``H_c <- F H_c`` (:func:`.caustics.disc_density`), not over the
    element alone.
    """
    if params.specular == "off" or not has_specular(model):
        return None, None, None
    if params.direct == "discrete" and T.S is not None:
        return None, None, None
    if progress:
        progress.stage("caustics (photons)", 1)
    t = time.perf_counter()
    stats: dict = {}
    photons = params.photons or auto_photons(len(els))
    H_c, kept = caustic_photons(model.mi_scene, els, [s.mi_shape for s in model.shapes],
                                photons, seed=params.seed, indirect=T.S is None, stats=stats)
    H_c = disc_density(H_c, T.F)
    seconds["caustics"] = time.perf_counter() - t
    if progress:
        progress.advance(1)
    return H_c, stats, kept


def check_emitters(model: SceneModel, direct: str) -> None:
    """Refuse emitters the solver cannot take, and delta lights without shooting.

    Raises
    ------
    DiscradError
        An emitter type not in :data:`EMITTERS` (named).
    ParameterError
        ``direct="discrete"`` with a delta light (point, spot, projector, directional) or a
        sky with its sun (a disc of half a degree: the discrete directions miss it, measured
        0.21 of path's brightness on a plate and box under ``sunsky``).
    """
    for e in model.emitters:
        if e.type not in EMITTERS:
            raise DiscradError(f"emitter type {e.type!r} is not supported by the radiosity "
                               f"solver; supported: area lights, {', '.join(EMITTERS.values())}")
    delta = sorted({EMITTERS[e.type] for e in model.emitters if e.delta})
    if direct == "discrete" and delta:
        raise ParameterError("direct", direct, template=(
            f"{', '.join(delta)} lights need {{direct}} shoot (a light at a point or from a "
            f"single direction has no surface or direction to be gathered from)"))
    suns = sorted({EMITTERS[e.type] for e in model.emitters
                   if np.max(e.params.get("sun_scale", 0.0)) > 0})
    if direct == "discrete" and suns:
        raise ParameterError("direct", direct, template=(
            f"the sun of {', '.join(suns)} is too small for the discrete directions: it needs "
            f"{{direct}} shoot (or sun_scale 0 for the sky alone)"))


def _transport(els: Elements, params: Params, progress, seconds: dict, env=None) -> Transport:
    """The transport of ``params.method`` over the discrete sphere, widened by the receiver
    footprint; its time goes to ``seconds["transport"]``.  ``env``: the environment's radiance
    per direction (:func:`.direct.environment_radiance`), gathered by escaping directions."""
    full = params.method == "sphere"
    omega, dOmega = dirs.discrete_sphere(params.sphere_radius, half=not full, nodes=params.nodes)
    if params.rotation:  # a rotation keeps the weights and the antipodal pairs of the half set
        from scipy.spatial.transform import Rotation

        omega = omega @ Rotation.random(random_state=params.rotation).as_matrix().T
    if progress:
        progress.stage(f"transport ({params.method})", len(omega))
    t = time.perf_counter()
    if params.method == "lines":
        from ..transport import lines

        T = lines.build(els, omega, dOmega, spacing=params.line_spacing, env=env,
                        progress=(lambda k: progress.advance(1)) if progress else None)
    else:
        from ..transport import sphere

        T = sphere.build(els, omega, dOmega, env=env,
                         progress=(lambda k: progress.advance(1)) if progress else None)
    if params.footprint > 0:
        T = widen(T, els, params.footprint)
    seconds["transport"] = time.perf_counter() - t
    return T


def _specular_links(model: SceneModel, els: Elements, T: Transport, params: Params, progress,
                    seconds: dict) -> Transport:
    """``T`` with the extended form factors through specular chains (:mod:`..transport.specular`)
    when ``specular="on"`` and the scene has specular shapes; time in ``seconds["links"]``."""
    from ..transport.specular import specular_links, specular_shapes

    if params.specular == "off" or not specular_shapes(model.shapes):
        return T
    if progress:
        progress.stage("specular links", 1)
    t = time.perf_counter()
    S, stats = specular_links(model, els, seed=params.seed)
    seconds["links"] = time.perf_counter() - t
    if progress:
        progress.advance(1)
    if S is None:
        return T
    return replace(T, S=S, stats=dict(T.stats, specular=stats))
