"""``lfbench export LF OUT --format hci|png``: a light field in the layout other tools read."""

from __future__ import annotations



def register(sub) -> None:
    p = sub.add_parser("export", help="write a light field as an HCI benchmark folder or a folder of PNG views",
                       description="Write any light field lfbench can load (its own folders, HCI, Stanford, PNG views) "
                                   "as an HCI 4D benchmark folder (input_CamNNN.png, parameters.cfg, PFM ground truth) "
                                   "or as RR_CC.png views, for the HCI evaluation toolkit, the FDL toolbox or SLFR.")
    p.add_argument("lightfield", help="a light-field folder")
    p.add_argument("out", help="a new or empty folder")
    p.add_argument("--format", choices=("hci", "png"), default="hci", help="layout (default hci)")
    p.add_argument("--bits", type=int, choices=(8, 16), default=8, help="bits per sample of the PNGs (png only: 16)")
    p.add_argument("--linear", action="store_true", help="the input folder's PNGs hold linear values, not sRGB")
    p.add_argument("--force", action="store_true", help="write into a non-empty OUT that lfbench did not create")
    p.set_defaults(func=_export)


def _export(args) -> int:
    from lfbench.core.formats.export import export

    files = export(args.lightfield, args.out, format=args.format, bits=args.bits, force=args.force, linear=args.linear)
    print(f"{args.out}: {len(files)} files ({args.format})")
    return 0
