"""What a scene needs rendered: its light transport, and the hard-case category it stands for.

A scene's sidecar may state ``transport`` (:data:`TRANSPORTS`) and ``category`` (:data:`CATEGORIES`);
the renderer then takes the integrator, its path depth and the spp caps from the transport instead
of the scene file's own ``<integrator>``, so that a scene pays only for what its light needs:

* ``emission``: unlit textured emitters seen directly (every built-in scene and the Lambertian
  families): path depth 1, one ray per sample;
* ``direct``: lit diffuse surfaces (emitter sampling): depth 2;
* ``glossy``: rough and smooth conductors, rough plastic, rough dielectrics lit by the textured
  emitters around them: depth 4 (a reflection of a reflection, a ray into and out of a sphere of glass)
  and a higher spp cap for the views (their noise falls slowly);
* ``transparent``: thin glass panes (``thindielectric``) and other pass-through surfaces before the
  scene: depth 6 (the pane's two events and what lies behind it).

Ground truth stays one pixel-centre ray to the FIRST surface it meets (:mod:`lfbench.render.renderer`):
a glossy surface gets its own depth, not the reflected one; a glass pane or a wire's pixel gets the
front surface's depth, so a method given the map is told where the front is, not what shows through
it.  That is the hard case: one disparity per pixel is wrong there.  Where the front surface covers
a pixel only in part (sub-pixel wires, gauze) the views mix it with what lies behind.

A scene without ``transport`` renders with its file's integrator (a user's scene keeps control).
Volumes (``volpath``) are not modelled: no built-in scene has one.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Transport:
    """The integrator and sample budget one kind of light transport needs."""

    name: str
    max_depth: int  # Mitsuba's: 1 = emitters seen directly, 2 = direct lighting, ...
    view_cap_factor: int  # the views' spp cap is this many times RenderQuality's (their noise falls slowly)
    what: str

    def integrator(self) -> dict:
        """The Mitsuba integrator as ``load_dict`` takes it."""
        return {"type": "path", "max_depth": int(self.max_depth)}


TRANSPORTS = {
    "emission": Transport("emission", 1, 1, "textured emitters seen directly"),
    "direct": Transport("direct", 2, 1, "lit diffuse surfaces"),
    "glossy": Transport("glossy", 4, 4, "glossy and mirror surfaces, glass"),
    "transparent": Transport("transparent", 6, 2, "panes and pass-through surfaces before the scene"),
}

#: The hard-case categories a scene (or a suite group) may say it stands for; "" = none.
CATEGORIES = {
    "": "an ordinary Lambertian scene",
    "glossy": "view-dependent colour: rough conductors and dielectrics, a mirror",
    "transparent": "what shows through a front surface: glass panes, gauze (mixed pixels)",
    "subpixel": "structures thinner than a pixel: wires, strands",
    "textureless": "flat colour and repetitive regions: disparity cannot be estimated there",
    "noise": "sensor noise (Gaussian + Poisson) added to the views, not the references",
    "nyquist": "textures near the Nyquist frequency",
    "wide": "very large disparities (a wide baseline)",
    "focus_far": "focus at the far end of the disparity range",
    "focus_near": "focus at the near end of the disparity range",
    "occlusion": "many depth layers and occluders",
}


#: What the ground-truth depth and disparity hold where no single depth explains a pixel (one line).
GROUND_TRUTH_RULE = ("depth and disparity of the FIRST surface a pixel-centre ray meets: a glossy surface's own (not "
                     "the reflected one), a glass pane's or a wire's (not what shows through or around it)")


def transport_of(name: str, where: str = "transport") -> Transport:
    """The :class:`Transport` called ``name``; ValueError naming ``where`` and the known ones otherwise."""
    if name not in TRANSPORTS:
        raise ValueError(f"{where} must be one of {', '.join(TRANSPORTS)}, got {name!r}")
    return TRANSPORTS[name]


def check_category(name: str, where: str = "category") -> str:
    if not isinstance(name, str) or name not in CATEGORIES:
        raise ValueError(f"{where} must be one of {', '.join(repr(c) for c in CATEGORIES)}, got {name!r}")
    return name
