"""Options shared by several ``discrad`` commands, and their conversion to library parameters.

Choice lists and defaults come from the library (its tuples of allowed values, its dataclasses'
defaults), so a new mode there is a new choice here.
"""

from __future__ import annotations

import click

from ..display.meshes import MESH_MODES, MeshParams
from ..display.point_radiance import MODES as TRANSFER_MODES
from ..display.subdivide import CRITERIA
from ..render.images import INTEGRATORS
from ..solve.caustics import SPECULAR_MODES
from ..solve.direct import DIRECT_MODES
from ..solve.pipeline import DEFAULT_SPHERE_RADIUS, Params
from ..solve.sweeps import SOLVERS
from ..transport import METHODS
from ..transport.directions import NODES
from ..voxels.topology import MODES as SIMPLE_POINT_MODES
from ..voxels.voxelize import DEFAULT_RESOLUTION
from .app import UserError

#: the integrators that render with a solution (``render``, ``flythrough``)
SOLUTION_INTEGRATORS = tuple(k for k, plugin in INTEGRATORS.items()
                             if plugin.startswith("discrad"))

MESH_KEYS = ("mesh", "transfer", "transfer_radius", "simple_points", "min_size", "size_limit",
             "sensitivity", "criterion", "control_density", "max_edge")


def _apply(f, opts):
    for o in reversed(opts):
        f = o(f)
    return f


def json_option(f):
    return click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")(f)


def scene_params(f):
    return click.option("-D", "--define", "defines", multiple=True, metavar="NAME=VALUE",
                        help="Set an XML $parameter (repeatable), e.g. -D wall_thickness=0.01.")(f)


def parse_defines(defines) -> dict:
    """``("rho=0.8", ...)`` -> ``{"rho": "0.8", ...}`` (the scene's $parameters)."""
    out = {}
    for d in defines:
        if "=" not in d:
            raise UserError(f"--define expects NAME=VALUE, got {d!r}")
        k, v = d.split("=", 1)
        if not k.strip().isidentifier():
            raise UserError(f"--define expects NAME=VALUE with a parameter name, got {d!r}")
        out[k.strip()] = v.strip()
    return out


def solve_options(f):
    """The solve's parameters (:class:`~mitsuba_discrad.solve.pipeline.Params`) as options."""
    return _apply(f, [
        click.option("--method", type=click.Choice(METHODS), default=Params.method,
                     show_default=True, help="Transport: discrete lines (fast) or the seed's "
                     "per-element rays through the discrete sphere."),
        click.option("--solver", type=click.Choice(SOLVERS),
                     default=Params.solver, show_default=True),
        click.option("--resolution", type=int, default=DEFAULT_RESOLUTION, show_default=True,
                     help="Voxels along the longest side of the scene's bounding box."),
        click.option("--voxel-size", type=float, default=None,
                     help="Voxel edge length (overrides --resolution)."),
        click.option("--sphere-radius", type=float, default=DEFAULT_SPHERE_RADIUS,
                     show_default=True, help="Radius R of the discrete sphere (sets the "
                     "direction count, ~19 R^2: R 5, 486)."),
        click.option("--nodes", type=click.Choice(NODES), default=Params.nodes,
                     show_default=True, help="One direction per outer surfel (centroid), "
                     "per sphere voxel (the seed), or as many as surfel on a spherical "
                     "Fibonacci lattice (no preferred axis)."),
        click.option("--direct", type=click.Choice(DIRECT_MODES), default=Params.direct,
                     show_default=True, help="Direct light of every light (area, point, spot, "
                     "projector, directional, constant, envmap, sunsky) shot by Mitsuba's "
                     "emitter sampling, or gathered along the discrete directions like "
                     "everything else (area lights and environments only: point, spot, "
                     "projector, directional lights and a sky's sun need shoot)."),
        click.option("--direct-samples", type=int, default=Params.direct_samples,
                     show_default=True, help="The most emitter samples per element (--direct "
                     "shoot): a quarter on every element, all of them where visibility "
                     "varies (penumbrae)."),
        click.option("--specular", type=click.Choice(SPECULAR_MODES), default=Params.specular,
                     show_default=True, help="Light through or off mirrors, glass and null "
                     "surfaces onto diffuse ones, shot from the emitters as photons and added "
                     "to the direct light (caustics); off: those surfaces are black and opaque "
                     "to the radiosity."),
        click.option("--photons", type=int, default=Params.photons, show_default=True,
                     help="Photons shot with --specular on (0: auto, 64 per element within "
                     "2^18..2^23)."),
        click.option("--footprint", type=float, default=Params.footprint, show_default=True,
                     help="Receiver footprint (voxel sizes): each element's gathered indirect "
                     "light is averaged over a disc of its own plane (less voxel-sized "
                     "noise, indirect light blurred over the disc); 0: off."),
        click.option("--tol", type=float, default=Params.tol, show_default=True,
                     help="Stop when the max relative change between sweeps is below it."),
        click.option("--max-iterations", type=int, default=Params.max_iterations,
                     show_default=True),
        click.option("--max-memory", type=float, default=Params.max_memory / 2**30,
                     show_default=True, help="Refuse solves estimated to need more (GiB)."),
    ])


def mesh_options(f):
    """The display meshes' parameters (:class:`~mitsuba_discrad.display.meshes.MeshParams`)."""
    d = MeshParams()
    return _apply(f, [
        click.option("--mesh", type=click.Choice(MESH_MODES), default=d.mesh, show_default=True,
                     help="Display meshes: adaptive subdivision where radiance varies, uniform "
                     "subdivision, or the scene's own triangles."),
        click.option("--transfer", type=click.Choice(TRANSFER_MODES),
                     default=d.transfer, show_default=True,
                     help="Vertex radiance from elements of the same shape, side and "
                     "orientation, or the seed's plain average of all elements around."),
        click.option("--transfer-radius", type=float, default=d.transfer_radius,
                     show_default=True,
                     help="Radius of the averaging kernel around each vertex (voxel sizes)."),
        click.option("--simple-points", type=click.Choice(SIMPLE_POINT_MODES),
                     default=d.simple_points, show_default=True,
                     help="Remove non-visible 26-simple voxels (or all simple voxels) before "
                     "the vertex transfer (the seed's chapter 4)."),
        click.option("--min-size", type=float, default=d.min_size, show_default=True,
                     help="Never split a triangle smaller than this (voxel sizes)."),
        click.option("--size-limit", type=float, default=d.size_limit, show_default=True,
                     help="sigma: small/large triangle limit (voxel sizes); 0: all triangles "
                     "are large (split when s d l > 1)."),
        click.option("--sensitivity", type=float, default=d.sensitivity, show_default=True,
                     help="s: the higher, the more splitting."),
        click.option("--criterion", type=click.Choice(CRITERIA),
                     default=d.criterion, show_default=True,
                     help="Split where Gouraud interpolation is wrong, or (the seed's reading) "
                     "where the control points' colours are far apart."),
        click.option("--control-density", type=int, default=d.control_density,
                     show_default=True, help="Control points per triangle edge."),
        click.option("--max-edge", type=float, default=d.max_edge, show_default=True,
                     help="Uniform mode: longest edge (voxel sizes)."),
    ])


def quality_options(f):
    """``--quality``, ``--target-error`` and ``--error-estimate`` (:mod:`..solve.quality`)."""
    from ..solve.quality import QUALITIES

    return _apply(f, [
        click.option("--quality", type=click.Choice(QUALITIES), default=None,
                     help="Resolution, directions and direct samples chosen for the scene "
                     "(its size, its lights' sizes) at this level; with the solve's error "
                     "estimate. Not with --resolution, --voxel-size, --sphere-radius, "
                     "--direct-samples."),
        click.option("--target-error", type=float, default=None, metavar="E",
                     help="Raise the level from draft until the estimated largest relative "
                     "error of a shape's mean radiance is below E (e.g. 0.01), at most "
                     "4 solves."),
        click.option("--error-estimate", "want_estimate", is_flag=True,
                     help="Estimate the solve's error (one more solve at half the "
                     "resolution, rotated directions: ~0.3x) into the JSON's error_estimate."),
    ])


#: the options a quality level or a target error sets
QUALITY_SETS = ("resolution", "voxel_size", "sphere_radius", "direct_samples")


def make_mesh_params(opts: dict) -> MeshParams:
    """Pop the mesh options out of ``opts`` into a MeshParams."""
    return MeshParams(**{k: opts.pop(k) for k in MESH_KEYS})


def make_params(method, solver, resolution, voxel_size, sphere_radius, nodes, direct,
                direct_samples, footprint, tol, max_iterations, max_memory,
                specular=Params.specular, photons=Params.photons) -> Params:
    """The solve options as :class:`~mitsuba_discrad.solve.pipeline.Params` (``max_memory``
    given in GiB)."""
    return Params(method=method, solver=solver, resolution=resolution, voxel_size=voxel_size,
                  sphere_radius=sphere_radius, nodes=nodes, direct=direct,
                  direct_samples=direct_samples, footprint=footprint, tol=tol,
                  max_iterations=max_iterations,
                  max_memory=int(max_memory * 2**30), specular=specular, photons=photons)
