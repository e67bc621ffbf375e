"""Mitsuba BSDFs -> what the radiosity needs: a material class and a diffuse reflectance.

One rule per kind of Mitsuba BSDF, read from its lobe flags (so that wrappers such as
``twosided`` are seen through), :func:`classify_bsdf`:

====================  =============================================================
``diffuse``           only a diffuse reflection lobe
``plastic``           diffuse base + smooth (delta) specular coat
``delta``             only delta lobes (conductor, dielectric, thindielectric)
``glossy``            any glossy lobe (rough* plugins)
``none``              no lobe at all (``null``: invisible to light)
``other``             anything else
====================  =============================================================

The reflectance ``rho`` the solver uses is the BSDF's diffuse reflectance (Mitsuba's
``eval_diffuse_reflectance``), evaluated at points of the surface (textures included,
:func:`eval_reflectance`); ``delta`` and ``none`` reflect nothing diffusely; for ``plastic`` and
``glossy`` it is scaled to the BSDF's whole hemispherical albedo (:func:`albedo`), so that the
radiosity, which can only move light diffusely, neither loses nor creates energy.
"""

from __future__ import annotations

import numpy as np


def classify_bsdf(bsdf) -> tuple[str, str, bool]:
    """Material class, BSDF class name and two-sidedness of a Mitsuba BSDF (or None)."""
    import mitsuba as mi

    if bsdf is None:
        return "none", "None", False
    flags = bsdf.flags()
    F = mi.BSDFFlags

    def has(f):
        return mi.has_flag(flags, f)

    two_sided = has(F.BackSide)
    diffuse = has(F.DiffuseReflection)
    delta = has(F.DeltaReflection) or has(F.DeltaTransmission)
    glossy = has(F.GlossyReflection) or has(F.GlossyTransmission)
    if glossy:
        material = "glossy"
    elif diffuse and delta:
        material = "plastic"
    elif diffuse and not has(F.DiffuseTransmission):
        material = "diffuse"
    elif delta and not diffuse:
        material = "delta" if not (has(F.Null) and not has(F.DeltaReflection)) else "none"
    elif has(F.Null) or int(flags) == 0:
        material = "none"
    else:
        material = "other"
    return material, bsdf.class_name(), two_sided


def _make_si(points, normals, uv):
    import drjit as dr
    import mitsuba as mi

    n = len(points)
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.p = mi.Point3f(*[points[:, k].astype(np.float32) for k in range(3)])
    si.n = mi.Normal3f(*[normals[:, k].astype(np.float32) for k in range(3)])
    si.sh_frame = mi.Frame3f(si.n)
    si.uv = mi.Point2f(uv[:, 0].astype(np.float32), uv[:, 1].astype(np.float32))
    si.wi = mi.Vector3f(0, 0, 1)
    si.time = 0
    return si


def eval_field(fn, points, normals, uv) -> np.ndarray:
    """Evaluate a Mitsuba spectrum-valued function of a SurfaceInteraction at points, (k, 3).

    Used for reflectance (here) and for the emitted radiance of area lights (:mod:`.model`).
    """
    if len(points) == 0:
        return np.zeros((0, 3))
    si = _make_si(points, normals, uv)
    value = np.array(fn(si), dtype=np.float64)
    value = value.reshape(3, -1).T if value.shape[0] == 3 and value.ndim == 2 else value
    return np.broadcast_to(value.reshape(-1, 3) if value.size != 3 else value.reshape(1, 3),
                           (len(points), 3)).copy()


def face_reflectance(bsdf, points, normals, uv, material) -> tuple[np.ndarray, bool]:
    """Diffuse reflectance (k, 3) at points of a surface, and whether it varies (a texture).

    ``material`` is the class from :func:`classify_bsdf`: ``none`` and ``delta`` give zero,
    ``plastic`` and ``glossy`` the base's reflectance scaled to the BSDF's whole albedo.
    """
    if bsdf is None or material in ("none", "delta"):
        return np.zeros((len(points), 3)), False
    rho = eval_field(lambda si: bsdf.eval_diffuse_reflectance(si), points, normals, uv)
    textured = bool(np.ptp(rho, axis=0).max() > 0) if len(rho) else False
    if material in ("plastic", "glossy") and len(rho):
        # the base's reflectance is not what a coated surface reflects (Fresnel in and out,
        # internal reflections, the coat itself): the radiosity, which can only move light
        # diffusely, takes the BSDF's whole albedo, so that no energy is lost or created
        a = albedo(bsdf)
        base = eval_field(lambda si: bsdf.eval_diffuse_reflectance(si), points[:1],
                          normals[:1], uv[:1])[0]
        rho = rho * np.where(base > 0, a / np.maximum(base, 1e-12), 0.0)
    return rho, textured


def albedo(bsdf, lobes: str = "all", samples: int = 1 << 16, seed: int = 0) -> np.ndarray:
    """Hemispherical albedo of a BSDF (``lobes="all"``) or of its diffuse lobe (``"diffuse"``),
    cosine-weighted over viewing directions, by Monte Carlo with Mitsuba's own sampling,
    (3,) float.  For a Lambertian BSDF both are rho.
    """
    import drjit as dr
    import mitsuba as mi

    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(seed, samples)
    si = dr.zeros(mi.SurfaceInteraction3f, samples)
    si.n = mi.Normal3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(si.n)
    si.wi = mi.warp.square_to_cosine_hemisphere(sampler.next_2d())
    ctx = mi.BSDFContext()
    if lobes == "diffuse":
        ctx.type_mask = int(mi.BSDFFlags.DiffuseReflection)
    elif lobes != "all":
        raise ValueError(f"lobes must be 'all' or 'diffuse', got {lobes!r}")
    _, w = bsdf.sample(ctx, si, sampler.next_1d(), sampler.next_2d())
    return np.array([float(np.mean(np.array(w[c]))) for c in range(3)])


def eval_reflectance(shape, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Diffuse reflectance at points given by face index and barycentric coordinates.

    Parameters
    ----------
    shape : ShapeModel
        The shape (:mod:`.model`; its ``mi_shape`` BSDF is evaluated when it is textured).
    face : (k,) int
    bary : (k, 3) float
        Barycentric weights of the three corners of ``F[face]``.

    Returns
    -------
    (k, 3) float64
    """
    if not shape.textured or shape.mi_shape is None:
        return shape.rho[face]
    tri = shape.F[face]
    p = np.einsum("kj,kjd->kd", bary, shape.V[tri])
    uv = np.einsum("kj,kjd->kd", bary, shape.uv[tri]) if shape.uv is not None else \
        np.zeros((len(face), 2))
    bsdf = shape.mi_shape.bsdf()
    return eval_field(lambda si: bsdf.eval_diffuse_reflectance(si), p, shape.N[face], uv)
