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

``bumpmap`` and ``normalmap`` only tilt the shading frame: the radiosity takes their nested BSDF
(:func:`radiosity_bsdf`), the hybrid integrator samples the whole BSDF (bump included) at the
true ``uv`` of each hit.  A bump texture Mitsuba cannot differentiate (anything but a bitmap:
``Texture::eval_1_grad`` not implemented) is refused at import (:func:`check_bsdf`).

Per Mitsuba BSDF, what the radiosity takes (``rho`` of its elements) and what the hybrid
integrator traces (the rest of the BSDF is Mitsuba's own, sampled at the hit).  *Opaque*: light
through the surface is lost to the radiosity (a dark shadow, no caustics), warned at import
(:func:`see_through`); *photons*: with the solve's ``specular="on"`` (the default) light through
or off the surface reaches the diffuse elements (``delta`` and ``none`` classes: the emitters'
light by photons, :mod:`..solve.caustics`; a ``conductor`` is a mirror for them, a
``dielectric`` and a ``thindielectric`` refract and reflect with Mitsuba's Fresnel weights, a
``null`` surface passes them; with ``specular="off"`` a delta surface is black and opaque as
before); *stand-in*: Mitsuba cannot sample the BSDF's lobes apart
(:func:`splits_lobes`), so the hybrid renders the shape with :func:`render_bsdf`, warned
(``principled`` too ignores the type mask, but :mod:`.principled` splits it exactly, unwarned):

===================  ========  =======================================  ============================
BSDF                 class     radiosity (``rho``)                      traced by the hybrid
===================  ========  =======================================  ============================
``diffuse``          diffuse   the reflectance (textured: per sample)   nothing
``twosided``         nested's  the nested BSDF's rule, on both sides    the nested's
``plastic``          plastic   base scaled to the whole albedo          the specular coat
``roughplastic``     glossy    base scaled to the whole albedo          the glossy coat
``conductor``        delta     nothing (black); photons: mirror         the mirror reflection
``roughconductor``   glossy    the whole albedo                         the glossy lobe
``dielectric``       delta     nothing (black); photons: refract        reflection/refraction
``roughdielectric``  glossy    the whole albedo, opaque                 both glossy lobes
``thindielectric``   delta     nothing (black); photons: transmit       reflection/transmission
``blendbsdf``        by flags  diffuse part scaled to whole albedo      its delta/glossy parts
``mask``             by flags  the nested's, opaque (opacity ignored)   stand-in: blend of null and
                                                                        nested by the opacity
``bumpmap``          nested's  the nested BSDF (no bump)                nested, bump at true uv
``normalmap``        nested's  the nested BSDF (no normal map)          nested, map at true uv
``principled``       glossy    diffuse lobe scaled to whole albedo      its glossy lobes, apart
                                                                        (:mod:`.principled`: exact)
``principledthin``   glossy    the whole albedo, opaque                 stand-in: diffuse of the
                                                                        whole albedo (no highlight)
``pplastic``         glossy    the whole albedo                         stand-in, as principledthin
``hair``             glossy    the whole albedo, opaque                 its glossy lobes
``measured``         glossy    the whole albedo                         the measured lobe
``null``             none      nothing (not voxelised; the direct       nothing (seen through)
                               light's rays pass through it)
===================  ========  =======================================  ============================

(``measured`` needs its data file, which Mitsuba loads; its rule is read from its flags like
any other, untested here for want of a file.)

With ``glossy=radiosity`` the hybrid treats glossy lobes as diffuse too (the radiosity's incident
radiance weighted by them).  A surface is *textured* (reflectance evaluated at every sample of
the voxelisation instead of once per face) when its BSDF has a spatially varying texture
(:func:`has_texture`), an emitter when its ``radiance`` is one (:func:`eval_emission`).
"""

from __future__ import annotations

import warnings

import numpy as np

from .traversal import children

#: BSDF classes whose lobes Mitsuba samples apart correctly (not probed, see
#: :func:`splits_lobes`)
PLAIN_BSDFS = ("SmoothDiffuse", "SmoothPlastic", "RoughPlastic", "SmoothConductor",
               "RoughConductor", "SmoothDielectric", "RoughDielectric", "ThinDielectric")

#: BSDFs that only perturb the shading frame of a nested BSDF (Mitsuba class names)
FRAME_WRAPPERS = ("BumpMap", "NormalMap")


def radiosity_bsdf(bsdf):
    """The BSDF the radiosity takes: ``bumpmap``/``normalmap`` unwrapped to their nested BSDF."""
    while bsdf is not None and bsdf.class_name() in FRAME_WRAPPERS:
        bsdf = children(bsdf).get("nested_bsdf")
    return bsdf


def has_texture(obj, _depth: int = 0) -> bool:
    """Whether a BSDF (or emitter) has a spatially varying texture that changes its reflectance
    (or radiance); the height/normal textures of ``bumpmap``/``normalmap`` do not count."""
    import mitsuba as mi

    if obj is None or _depth > 16:
        return False
    for name, child in children(obj).items():
        if isinstance(child, mi.Texture):
            if obj.class_name() in FRAME_WRAPPERS and name != "nested_bsdf":
                continue
            if child.is_spatially_varying():
                return True
        elif has_texture(child, _depth + 1):
            return True
    return False


def check_bsdf(bsdf, shape_id: str = "") -> None:
    """Refuse a BSDF the renderer cannot evaluate: a ``bumpmap`` whose height texture Mitsuba
    cannot differentiate (``Texture::eval_1_grad``: only bitmaps implement it).

    Raises
    ------
    SceneError
        One line naming the shape and the texture.
    """
    import drjit as dr
    import mitsuba as mi

    from ..errors import SceneError

    while bsdf is not None and bsdf.class_name() in FRAME_WRAPPERS:
        kids = children(bsdf)
        tex = kids.get("nested_texture")
        if bsdf.class_name() == "BumpMap" and tex is not None:
            try:
                tex.eval_1_grad(dr.zeros(mi.SurfaceInteraction3f, 1))
            except RuntimeError:
                raise SceneError(
                    f"shape {shape_id!r}: the bumpmap's height texture is a "
                    f"{tex.class_name()}, which Mitsuba cannot differentiate "
                    f"(Texture::eval_1_grad); use a bitmap texture") from None
        bsdf = kids.get("nested_bsdf")


def classify_bsdf(bsdf) -> tuple[str, str, bool]:
    """Material class, BSDF class name and two-sidedness of a Mitsuba BSDF (or None).

    The class is that of :func:`radiosity_bsdf` (a bump map's nested BSDF); the name is the
    BSDF's own.
    """
    import mitsuba as mi

    if bsdf is None:
        return "none", "None", False
    name = bsdf.class_name()
    bsdf = radiosity_bsdf(bsdf)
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
    return material, name, two_sided


def _make_si(points, normals, uv):
    import drjit as dr
    import mitsuba as mi

    n = len(points)
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.p = mi.Point3f(*[points[:, k].astype(np.float32) for k in range(3)])
    si.n = mi.Normal3f(*[normals[:, k].astype(np.float32) for k in range(3)])
    si.sh_frame = mi.Frame3f(si.n)
    # a valid parameterisation (no BSDF may see dp_du = dp_dv = 0: a bump map's frame is NaN)
    si.dp_du, si.dp_dv = si.sh_frame.s, si.sh_frame.t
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
    bsdf = radiosity_bsdf(bsdf)
    if bsdf is None or material in ("none", "delta"):
        return np.zeros((len(points), 3)), False
    rho = eval_field(lambda si: bsdf.eval_diffuse_reflectance(si), points, normals, uv)
    # a texture's values at the face centroids may all be equal (a checkerboard on two
    # triangles): whether the surface is textured is read from the BSDF's textures
    textured = has_texture(bsdf)
    if material in ("plastic", "glossy") and len(rho):
        # the base's reflectance is not what a coated surface reflects (Fresnel in and out,
        # internal reflections, the coat itself): the radiosity, which can only move light
        # diffusely, takes the BSDF's whole albedo, so that no energy is lost or created
        a = albedo(bsdf, uv=uv[0])
        base = eval_field(lambda si: bsdf.eval_diffuse_reflectance(si), points[:1],
                          normals[:1], uv[:1])[0]
        rho = rho * np.where(base > 0, a / np.maximum(base, 1e-12), 0.0)
    return rho, textured


def albedo(bsdf, lobes: str = "all", samples: int = 1 << 16, seed: int = 0,
           uv=(0.0, 0.0)) -> np.ndarray:
    """Hemispherical albedo of a BSDF (``lobes="all"``) or of its diffuse lobe (``"diffuse"``),
    cosine-weighted over viewing directions, by Monte Carlo with Mitsuba's own sampling,
    (3,) float, at texture coordinates ``uv``.  For a Lambertian BSDF both are rho.
    """
    import drjit as dr
    import mitsuba as mi

    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(seed, samples)
    si = dr.zeros(mi.SurfaceInteraction3f, samples)
    si.n = mi.Normal3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(si.n)
    # a valid frame and uv: a BSDF must not see dp_du = dp_dv = 0 (a bump map's NaN frame)
    si.dp_du, si.dp_dv = mi.Vector3f(1, 0, 0), mi.Vector3f(0, 1, 0)
    si.uv = mi.Point2f(float(uv[0]), float(uv[1]))
    si.wi = mi.warp.square_to_cosine_hemisphere(sampler.next_2d())
    ctx = mi.BSDFContext()
    if lobes == "diffuse":
        ctx.type_mask = int(mi.BSDFFlags.DiffuseReflection)
    elif lobes != "all":
        raise ValueError(f"lobes must be 'all' or 'diffuse', got {lobes!r}")
    _, w = bsdf.sample(ctx, si, sampler.next_1d(), sampler.next_2d())
    return np.array([float(np.mean(np.array(w[c]))) for c in range(3)])


#: relative mismatch between the BSDF sampled whole and sampled lobe by lobe above which its
#: lobes are taken not to be separable (:func:`splits_lobes`; Monte Carlo noise is < 1%, and
#: Mitsuba's ``blendbsdf`` sampled whole is 7% off the sum of its correct lobes)
SPLIT_TOLERANCE = 0.2


def splits_lobes(bsdf, samples: int = 1 << 14) -> bool:
    """Whether Mitsuba samples the lobes of ``bsdf`` apart correctly, as the hybrid integrator
    does (a ``BSDFContext`` type mask of diffuse, glossy, or delta + null lobes): the three
    albedos must add up to the albedo of the BSDF sampled whole.

    Mitsuba's ``principled`` and ``principledthin`` ignore the type mask (each part is the
    whole BSDF), ``pplastic`` samples its diffuse lobe alone with the wrong weight and
    ``mask`` divides a lobe sampled alone by the opacity; with them the hybrid would count
    light twice.
    """
    import drjit as dr
    import mitsuba as mi

    F = mi.BSDFFlags
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(0, samples)
    si = dr.zeros(mi.SurfaceInteraction3f, samples)
    si.n = mi.Normal3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(si.n)
    si.dp_du, si.dp_dv = mi.Vector3f(1, 0, 0), mi.Vector3f(0, 1, 0)
    si.wi = mi.warp.square_to_cosine_hemisphere(sampler.next_2d())
    u1, u2 = sampler.next_1d(), sampler.next_2d()
    out = []
    for mask in (F.All, F.Diffuse, F.Glossy, F.Delta | F.Null):
        ctx = mi.BSDFContext()
        ctx.type_mask = int(mask)
        _, w = bsdf.sample(ctx, si, u1, u2)
        out.append(float(np.mean(np.array(w))))
    whole, parts = out[0], sum(out[1:])
    return abs(parts - whole) <= SPLIT_TOLERANCE * max(whole, 1e-3)


def render_bsdf(bsdf, two_sided: bool, rho: np.ndarray):
    """The BSDF the hybrid renders a shape with, when Mitsuba cannot sample its lobes apart
    (:func:`splits_lobes`), else None (the shape's own BSDF):

    * ``mask``: a ``blendbsdf`` of ``null`` and the nested BSDF weighted by the opacity (the
      same BSDF, whose lobes Mitsuba samples apart);
    * ``principled`` (in ``twosided`` or not): the same BSDF, wrapped so that its diffuse lobe
      and its glossy lobes are sampled apart (:func:`.principled.split_principled`: exact);
    * anything else (``principledthin``, ``pplastic``): a ``diffuse`` BSDF of
      the whole albedo ``rho`` (the base colour texture, if it has one), two-sided as the shape:
      shaded from the radiosity like a diffuse surface, its highlights lost.
    """
    import mitsuba as mi

    kids = children(bsdf)
    if bsdf.class_name() == "MaskBSDF" or ("opacity" in kids and "nested_bsdf" in kids):
        return mi.load_dict({"type": "blendbsdf", "weight": kids["opacity"],
                             "see-through": {"type": "null"}, "nested": kids["nested_bsdf"]})
    inner = bsdf
    while inner.class_name() == "TwoSidedBRDF" and "brdf_0" in children(inner):
        inner = children(inner)["brdf_0"]
    if inner.class_name() == "Principled" and _one_sided_rule(bsdf):
        from .principled import split_principled

        split = split_principled(inner)
        return mi.load_dict({"type": "twosided", "bsdf": split}) if inner is not bsdf else split
    base = next((t for k, t in children(inner).items()
                 if k in ("base_color", "diffuse_reflectance", "reflectance")
                 and isinstance(t, mi.Texture) and t.is_spatially_varying()), None)
    d = {"type": "diffuse", "reflectance": base if base is not None else
         {"type": "rgb", "value": np.clip(np.asarray(rho, float), 0, 1).tolist()}}
    return mi.load_dict({"type": "twosided", "bsdf": d} if two_sided else d)


def see_through(bsdf) -> bool:
    """Whether light passes through a BSDF (a transmission or null lobe beside others): the
    radiosity treats such a surface as opaque."""
    import mitsuba as mi

    F = mi.BSDFFlags
    flags = bsdf.flags()
    return any(mi.has_flag(flags, f) for f in (F.DiffuseTransmission, F.GlossyTransmission,
                                               F.DeltaTransmission, F.Null))


def approximations(sid: str, bsdf, material: str, two_sided: bool, rho: np.ndarray,
                    emitting: bool = False):
    """Warn (once per shape) where the model approximates the BSDF, and return the BSDF the
    hybrid renders it with (:func:`render_bsdf`, None for its own).

    Approximated: a see-through BSDF with a glossy or diffuse lobe (rough glass, a mask's
    transparent part; :func:`see_through`) is opaque to the radiosity (purely specular glass and
    panes are not: their light reaches it by the specular links and the caustic photons); a
    BSDF whose lobes Mitsuba cannot sample apart (:func:`splits_lobes`) is rendered through a
    stand-in.  A ``null`` surface is not
    approximated: left out of the radiosity, passed through by the direct light's rays
    (solve/direct_kernel.py), its emission (if any) kept.
    """
    if bsdf is None or material == "none":
        return None
    notes, proxy = [], None
    if see_through(bsdf) and material != "delta":
        # a purely specular one (glass, a pane) passes its light on to the radiosity by the
        # specular links and caustic photons (solve --specular on); a rough one does not
        notes.append("the radiosity treats it as opaque (the light through it is lost: its "
                     "shadow is dark, no caustics); the hybrid traces what the camera sees "
                     "through it")
    if _leaf_class(bsdf) == "Principled" and _one_sided_rule(bsdf):
        proxy = render_bsdf(bsdf, two_sided, rho)  # exact: its lobes apart, no note
    elif _leaf_class(bsdf) not in PLAIN_BSDFS and not splits_lobes(bsdf):
        proxy = render_bsdf(bsdf, two_sided, rho.mean(0) if len(rho) else rho)
        notes.append("Mitsuba cannot sample its lobes apart: the hybrid renders it as "
                     + ("a blend of its nested BSDF and a null one, by the opacity"
                        if proxy.class_name() == "BlendBSDF" else
                        "diffuse with its whole albedo (highlights lost)"))
    if notes:
        # stacklevel: this, model._shape_model, load_scene, load_scene's caller
        warnings.warn(f"shape {sid!r} ({bsdf.class_name()} BSDF): " + "; ".join(notes),
                      stacklevel=4)
    return proxy


def _one_sided_rule(bsdf) -> bool:
    """Whether ``bsdf`` is one BSDF, or ``twosided`` with the same BSDF on both sides."""
    while bsdf.class_name() == "TwoSidedBRDF" and "brdf_0" in children(bsdf):
        kids = children(bsdf)
        if kids.get("brdf_1", kids["brdf_0"]) is not kids["brdf_0"]:
            return False
        bsdf = kids["brdf_0"]
    return True


def _leaf_class(bsdf) -> str:
    """The class of a BSDF, seen through ``twosided`` (whose sides share one rule)."""
    while bsdf.class_name() == "TwoSidedBRDF" and "brdf_0" in children(bsdf):
        bsdf = children(bsdf)["brdf_0"]
    return bsdf.class_name()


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
    bsdf = radiosity_bsdf(shape.mi_shape.bsdf())
    rho = eval_field(lambda si: bsdf.eval_diffuse_reflectance(si), p, shape.N[face], uv)
    if shape.material in ("plastic", "glossy"):
        # the same albedo scaling as the face values (:func:`face_reflectance`)
        base = eval_field(lambda si: bsdf.eval_diffuse_reflectance(si), p[:1],
                          shape.N[face[:1]], uv[:1])[0]
        rho = rho * np.where(base > 0, albedo(bsdf, uv=uv[0]) / np.maximum(base, 1e-12), 0.0)
    return rho


def subtriangle_centroids(n: int) -> np.ndarray:
    """Barycentric coordinates (n*n, 3) of the centroids of the ``n*n`` equal sub-triangles of
    a triangle split ``n`` times along each edge (an area-uniform set of points)."""
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    up = (i + j) < n
    down = (i + j) < n - 1
    b1 = np.concatenate([(i[up] + 1 / 3) / n, (i[down] + 2 / 3) / n])
    b2 = np.concatenate([(j[up] + 1 / 3) / n, (j[down] + 2 / 3) / n])
    return np.stack([1 - b1 - b2, b1, b2], 1)


def mean_reflectance(shape, budget: int = 1 << 16) -> np.ndarray:
    """Area mean of a shape's reflectance, (3,): the face values' mean for an untextured shape;
    for a textured one, the texture's mean over the surface, from about ``budget`` points
    (:func:`subtriangle_centroids` in every face, at least the centroid)."""
    area = shape.face_area
    if not shape.textured or shape.mi_shape is None:
        return (shape.rho * area[:, None]).sum(0) / max(float(area.sum()), 1e-300)
    n = max(1, int(np.sqrt(budget / max(len(shape.F), 1))))
    bary = subtriangle_centroids(n)
    face = np.repeat(np.arange(len(shape.F)), len(bary))
    rho = eval_reflectance(shape, face, np.tile(bary, (len(shape.F), 1)))
    w = area[face]
    return (rho * w[:, None]).sum(0) / max(float(w.sum()), 1e-300)


def eval_emission(shape, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Emitted radiance at points given by face index and barycentric coordinates, (k, 3).

    A textured area emitter (:func:`has_texture` of its ``radiance``) is evaluated at the
    points' ``uv``; otherwise the face values ``shape.Le[face]``.
    """
    sh = shape.mi_shape
    emitter = sh.emitter() if sh is not None else None
    if emitter is None or not has_texture(emitter):
        return shape.Le[face]
    tri = shape.F[face]
    p = np.einsum("kj,kjd->kd", bary, shape.V[tri])
    uv = np.einsum("kj,kjd->kd", bary, shape.uv[tri]) if shape.uv is not None else \
        np.zeros((len(face), 2))
    return eval_field(lambda si: emitter.eval(si), p, shape.N[face], uv)
