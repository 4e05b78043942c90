"""``lfbench scenes``: the built-in scenes with their grid and purpose."""

from __future__ import annotations

def register(sub) -> None:
    p = sub.add_parser("scenes", help="list the built-in scenes with their purpose")
    p.set_defaults(func=cmd_scenes)


def cmd_scenes(args) -> int:
    from lfbench.render.scene import builtin_scenes

    scenes = builtin_scenes()
    width = max(len(n) for n in scenes)
    for name, s in scenes.items():
        p = s.params
        grid = f"{p.views}x{p.views}@{p.size}" if p else "bbox defaults"
        print(f"{name:<{width}}  {grid:<11}  {s.purpose}")
        print(f"{'':<{width}}  {'':<11}  {s.path}")
    return 0
