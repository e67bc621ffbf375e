r"""Mitsuba's ``principled`` BSDF with its lobes sampled apart, for the hybrid integrator.

Mitsuba 3.9.1's ``principled`` ignores ``BSDFContext.type_mask``: its ``sample``, ``eval`` and
``pdf`` always give the whole BSDF (``src/bsdfs/principled.cpp`` reads only ``ctx.mode``), so
the hybrid, which asks for the diffuse lobe and for the traced lobes apart, would count the
light twice.  :class:`SplitPrincipled` wraps the very same ``principled`` object and answers
the type mask.  Its *diffuse lobe* is Mitsuba's component 0 (``DiffuseReflection``):

.. math::

    f_d \cos\theta_o = (1-m)(1-s)\,\frac{c}{\pi}\cos\theta_o\,
        \mathrm{lerp}\big(f_\text{diff} + f_\text{retro},\, f_\text{ss},\, \text{flatness}\big)
      + \text{sheen}\,(1-m)\,F_D\,c_\text{sheen}\cos\theta_o

(front side only; ``m`` metallic, ``s`` spec_trans, ``c`` base_color, the Disney diffuse
``f_diff = (1 - F_i/2)(1 - F_o/2)``, retro-reflection ``f_retro = R_r (F_o + F_i + F_o F_i
(R_r - 1))`` with ``R_r = 2 roughness cos^2 theta_d``, Schlick weights ``F = (1 - cos)^5``),
transcribed from ``principled.cpp``'s ``eval``; it is sampled by the cosine, as Mitsuba does.
The *traced lobes* (specular reflection, clearcoat, specular transmission) are the rest,
``f - f_d`` from Mitsuba's own ``eval``, sampled with Mitsuba's own ``sample`` (whose diffuse
choices then carry only the rest's weight: unbiased, a little noisier).  With both masks on it
is Mitsuba's ``principled`` unchanged.
"""

from __future__ import annotations

#: the plugin name :class:`SplitPrincipled` is registered under
PLUGIN = "discrad_split_principled"

#: the ``principled`` parameters the diffuse lobe reads (Mitsuba textures, always present:
#: ``principled.cpp`` gives every one a default)
DIFFUSE_PARAMS = ("base_color", "roughness", "metallic", "spec_trans", "flatness", "sheen",
                  "sheen_tint")

_registered = False


def _schlick_weight(cos):
    import drjit as dr

    m = dr.clip(1.0 - cos, 0.0, 1.0)
    return dr.square(dr.square(m)) * m


def _textures(bsdf) -> dict:
    """The :data:`DIFFUSE_PARAMS` textures of a ``principled`` BSDF (by its traversal)."""
    import mitsuba as mi

    from .traversal import children

    return {k: v for k, v in children(bsdf).items()
            if k in DIFFUSE_PARAMS and isinstance(v, mi.Texture)}


def _make_class():
    import drjit as dr
    import mitsuba as mi

    F = mi.BSDFFlags
    GLOSSY = int(F.Glossy)  # principled's other lobes are all glossy (no delta lobe)

    class SplitPrincipled(mi.BSDF):
        """``principled`` (property ``nested``) whose diffuse lobe and other lobes Mitsuba
        samples apart by ``BSDFContext.type_mask`` (module docstring)."""

        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            self.nested = props["nested"]
            self.tex = _textures(self.nested)
            self.m_flags = self.nested.flags()
            self.m_components = [self.nested.flags(i)
                                 for i in range(self.nested.component_count())]

        def _lobes(self, ctx):
            mask = int(ctx.type_mask)
            comp = int(ctx.component)
            diffuse = bool(mask & int(F.DiffuseReflection)) and comp in (0, 0xFFFFFFFF)
            rest = bool(mask & GLOSSY) and comp != 0
            return diffuse, rest

        def diffuse_value(self, si, wo, active=True):
            """The diffuse lobe's ``f cos theta_o`` (module docstring)."""
            t = self.tex
            cos_i, cos_o = mi.Frame3f.cos_theta(si.wi), mi.Frame3f.cos_theta(wo)
            c = t["base_color"].eval(si, active)
            metallic = t["metallic"].eval_1(si, active)
            rough = t["roughness"].eval_1(si, active)
            flat = t["flatness"].eval_1(si, active)
            sheen = t["sheen"].eval_1(si, active)
            brdf = (1.0 - metallic) * (1.0 - t["spec_trans"].eval_1(si, active))
            on = active & (cos_i > 0) & (cos_o > 0)
            wh = dr.normalize(si.wi + wo)
            Fo, Fi = _schlick_weight(cos_o), _schlick_weight(cos_i)
            f_diff = (1.0 - 0.5 * Fi) * (1.0 - 0.5 * Fo)
            cos_d = dr.dot(wh, wo)
            Rr = 2.0 * rough * dr.square(cos_d)
            f_retro = Rr * (Fo + Fi + Fo * Fi * (Rr - 1.0))
            Fss = dr.lerp(1.0, 0.5 * Rr, Fo) * dr.lerp(1.0, 0.5 * Rr, Fi)
            f_ss = 1.25 * (Fss * (1.0 / (cos_o + cos_i) - 0.5) + 0.5)
            value = brdf * cos_o * c * dr.inv_pi * dr.lerp(f_diff + f_retro, f_ss, flat)
            lum = mi.luminance(c)
            c_sheen = dr.lerp(1.0, dr.select(lum > 0, c / dr.maximum(lum, 1e-12), 1.0),
                              t["sheen_tint"].eval_1(si, active))
            value += dr.select(sheen > 0, sheen * (1.0 - metallic) * _schlick_weight(cos_d)
                               * c_sheen * cos_o, 0.0)
            return dr.select(on & (brdf >= 0), value, 0.0)

        def _rest(self, ctx, si, wo, active):
            f = self.nested.eval(mi.BSDFContext(ctx.mode), si, wo, active)
            return dr.maximum(f - self.diffuse_value(si, wo, active), 0.0)

        def sample(self, ctx, si, sample1, sample2, active=True):
            diffuse, rest = self._lobes(ctx)
            if diffuse and rest:
                return self.nested.sample(ctx, si, sample1, sample2, active)
            if rest:  # the whole BSDF sampled, weighted by its non-diffuse part
                bs, w = self.nested.sample(mi.BSDFContext(ctx.mode), si, sample1, sample2,
                                           active)
                on = active & (bs.pdf > 0)
                f = w * bs.pdf
                w = dr.select(on, dr.maximum(f - self.diffuse_value(si, bs.wo, on), 0.0)
                              / dr.maximum(bs.pdf, 1e-30), 0.0)
                d = mi.has_flag(bs.sampled_type, F.DiffuseReflection)
                bs.sampled_type = dr.select(d, mi.UInt32(int(F.GlossyReflection)),
                                            bs.sampled_type)
                return bs, w
            bs = dr.zeros(mi.BSDFSample3f)
            if not diffuse:
                return bs, mi.Spectrum(0.0)
            on = active & (mi.Frame3f.cos_theta(si.wi) > 0)
            bs.wo = mi.warp.square_to_cosine_hemisphere(sample2)
            bs.pdf = dr.select(on, mi.warp.square_to_cosine_hemisphere_pdf(bs.wo), 0.0)
            bs.eta = 1.0
            bs.sampled_type = mi.UInt32(int(F.DiffuseReflection))
            bs.sampled_component = mi.UInt32(0)
            on &= bs.pdf > 0
            w = self.diffuse_value(si, bs.wo, on) / dr.maximum(bs.pdf, 1e-30)
            return bs, dr.select(on, w, 0.0)

        def eval(self, ctx, si, wo, active=True):
            diffuse, rest = self._lobes(ctx)
            if diffuse and rest:
                return self.nested.eval(ctx, si, wo, active)
            if rest:
                return self._rest(ctx, si, wo, active)
            if diffuse:
                return self.diffuse_value(si, wo, active)
            return mi.Spectrum(0.0)

        def pdf(self, ctx, si, wo, active=True):
            diffuse, rest = self._lobes(ctx)
            if rest:
                return self.nested.pdf(mi.BSDFContext(ctx.mode), si, wo, active)
            if diffuse:
                on = active & (mi.Frame3f.cos_theta(si.wi) > 0)
                return dr.select(on, mi.warp.square_to_cosine_hemisphere_pdf(wo), 0.0)
            return mi.Float(0.0)

        def eval_pdf(self, ctx, si, wo, active=True):
            return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

        def eval_diffuse_reflectance(self, si, active=True):
            return self.nested.eval_diffuse_reflectance(si, active)

        def traverse(self, callback):
            pass

        def to_string(self):
            return f"SplitPrincipled[{self.nested}]"

    return SplitPrincipled


def split_principled(bsdf):
    """:class:`SplitPrincipled` around a Mitsuba ``principled`` BSDF (the same object)."""
    global _registered
    import mitsuba as mi

    if not _registered:
        cls = _make_class()
        mi.register_bsdf(PLUGIN, lambda props: cls(props))
        _registered = True
    return mi.load_dict({"type": PLUGIN, "nested": bsdf})
