"""``lfbench scenes``: the built-in scenes and the seeded scene families (``list``, ``show``, ``build``)."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("scenes", help="list the built-in scenes and scene families; show or build FAMILY:SEED",
                       description="Without a command: the list. `show NAME` prints what a scene (a built-in one or "
                                   "FAMILY:SEED of a family) holds; `build FAMILY:SEED --out DIR` writes its XML and "
                                   "sidecar (the same bytes for the same seed).")
    p.set_defaults(func=cmd_list)
    verbs = p.add_subparsers(dest="verb", metavar="{list,show,build}")
    verbs.add_parser("list", help="the built-in scenes and the families").set_defaults(func=cmd_list)
    show = verbs.add_parser("show", help="what a scene holds: grid, disparity range, depth layers, purpose")
    show.add_argument("name", help="a built-in scene or FAMILY:SEED")
    show.set_defaults(func=cmd_show)
    build = verbs.add_parser("build", help="write FAMILY:SEED's XML and sidecar into a folder")
    build.add_argument("name", help="FAMILY:SEED, e.g. layers:3")
    build.add_argument("--out", required=True, metavar="DIR", help="folder to write FAMILY_SEED.xml and .toml into")
    build.set_defaults(func=cmd_build)


def cmd_list(args) -> int:
    from lfbench.render.families import families
    from lfbench.render.scene import builtin_scenes

    scenes = builtin_scenes()
    fams = families()
    width = max(len(n) for n in [*scenes, *(f"{n}:SEED" for n in fams)])
    for name, s in scenes.items():
        p = s.params
        grid = f"{p.views}x{p.views}@{p.size}" if p else "bbox defaults"
        print(f"{name:<{width}}  {grid:<11}  {s.purpose}")
        print(f"{'':<{width}}  {'':<11}  {s.path}")
    print("\nscene families (a suite or command names a scene FAMILY:SEED; `lfbench scenes show FAMILY:SEED`):")
    for name, f in fams.items():
        lo, hi = f.disparity_width
        grid = f"{f.views}x{f.views}@{f.size}"
        print(f"{name + ':SEED':<{width}}  {grid:<11}  {f.purpose} Disparity width {lo:g}-{hi:g} px/view, "
              f"{f.count[0]}-{f.count[1]} objects.")
    return 0


def cmd_show(args) -> int:
    from lfbench.render.families import generate, parse_name
    from lfbench.render.scene import resolve_scene
    from lfbench.render.transport import CATEGORIES, GROUND_TRUTH_RULE, TRANSPORTS

    scene = resolve_scene(args.name)
    p = scene.resolved_params()
    print(f"scene      {scene.name}")
    print(f"purpose    {scene.purpose}")
    print(f"grid       {p.views}x{p.views} @ {p.size} px, fov {p.fov:g} deg, baseline {p.baseline:g}, "
          f"focal plane Z_F = {p.focus_distance:g}")
    if p.disparity_range:
        print(f"disparity  [{p.disparity_range[0]:.3f}, {p.disparity_range[1]:.3f}] px per view step (predicted)")
    if p.transport:
        t = TRANSPORTS[p.transport]
        print(f"transport  {t.name}: {t.what}; path tracer, max_depth {t.max_depth}")
    else:
        print("transport  not stated: the scene file's own integrator")
    print(f"category   {p.category or '(none)'}: {CATEGORIES[p.category]}")
    print(f"truth      {GROUND_TRUTH_RULE}")
    got = parse_name(args.name)
    if got is not None:
        layers = generate(*got).layers
        print(f"layers     {len(layers)} surfaces (kind: nearest .. farthest depth):")
        for layer in layers:
            print(f"           {layer.kind:<9} {layer.near:.3f} .. {layer.far:.3f}")
    print(f"file       {scene.path}")
    return 0


def cmd_build(args) -> int:
    from lfbench.render.families import build

    path = build(args.name, args.out)
    print(f"wrote {path} and {path.with_suffix('.toml')}")
    return 0
