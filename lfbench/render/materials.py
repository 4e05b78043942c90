"""Mitsuba XML of the surfaces the hard-case families draw besides textured emitters.

The Lambertian families' surfaces are area emitters with a textured radiance (:func:`emitter`).  The
glossy and transparent families (:mod:`lfbench.render.families`) also draw surfaces whose colour
depends on the view, each a Mitsuba BSDF lit by the scene's emitters and a textured environment
(:func:`environment`):

* rough conductors (gold, copper, aluminium, alpha 0.05-0.3) and a perfect mirror (``conductor``
  with material ``none``): the surface shows the reflected scene, at the reflected depth;
* rough plastic (a diffuse colour under a glossy coat);
* rough glass (``roughdielectric``): the background seen through, bent and flipped;
* thin glass panes (``thindielectric``, tinted): what lies behind shows through, a faint reflection
  of the environment on top.

In lit scenes the emitters get a black BSDF (:func:`emitter` with ``lit=True``): they stay pure
emitters and do not also reflect the environment.
"""

from __future__ import annotations

CONDUCTORS = ("Au", "Cu", "Al")
#: The BSDF of an emitter in a lit scene: it reflects nothing.
BLACK = '<bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>'


def _f(v: float) -> str:
    return f"{float(v):.6g}"


def _rgb(name: str, rgb) -> str:
    return f'<rgb name="{name}" value="{", ".join(_f(c) for c in rgb)}"/>'


def emitter(texture: str, lit: bool = False) -> str:
    """A textured area emitter (``$texdir/TEXTURE.png`` radiance); with ``lit`` also a black BSDF so that
    light falling on it adds nothing."""
    return (f'{BLACK if lit else ""}<emitter type="area"><texture type="bitmap" name="radiance">'
            f'<string name="filename" value="$texdir/{texture}.png"/></texture></emitter>')


def rough_conductor(material: str, alpha: float) -> str:
    if material not in CONDUCTORS:
        raise ValueError(f"material must be one of {', '.join(CONDUCTORS)}, got {material!r}")
    return (f'<bsdf type="roughconductor"><string name="material" value="{material}"/>'
            f'<float name="alpha" value="{_f(alpha)}"/></bsdf>')


def mirror() -> str:
    """A perfect mirror (100 % reflectance at every angle)."""
    return '<bsdf type="conductor"><string name="material" value="none"/></bsdf>'


def rough_plastic(diffuse, alpha: float) -> str:
    return f'<bsdf type="roughplastic">{_rgb("diffuse_reflectance", diffuse)}<float name="alpha" value="{_f(alpha)}"/></bsdf>'


def rough_glass(alpha: float) -> str:
    return f'<bsdf type="roughdielectric"><float name="alpha" value="{_f(alpha)}"/></bsdf>'


def pane(tint) -> str:
    """A thin tinted glass pane: transmission ``tint`` (reflection by Fresnel, about 8 % head-on)."""
    return f'<bsdf type="thindielectric">{_rgb("specular_transmittance", tint)}</bsdf>'


def environment(texture: str, scale: float) -> str:
    """A textured environment around the scene (a lat-long map of ``texture``): what the glossy surfaces
    reflect from the cameras' side, and the light on the plastics' diffuse colour."""
    return (f'<emitter type="envmap"><string name="filename" value="$texdir/{texture}.png"/>'
            f'<float name="scale" value="{_f(scale)}"/></emitter>')
