"""PFM (portable float map) files: read and write, as the HCI 4D benchmark stores disparity and depth.

Format (netpbm.sourceforge.net/doc/pfm.html): a header of three ASCII lines, ``Pf`` (one channel) or
``PF`` (three), ``width height``, and a scale whose sign gives the byte order (negative: little-endian),
then float32 samples with the rows stored **bottom-up**.  The HCI toolkit multiplies the samples by
``|scale|``; so does :func:`read_pfm` (``|scale| = 1`` in every HCI file).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["read_pfm", "write_pfm"]


def _line(f, path: Path, what: str) -> str:
    raw = f.readline()
    while raw.startswith(b"#"):  # comments, as the HCI toolkit skips them
        raw = f.readline()
    if not raw:
        raise ValueError(f"{path}: not a PFM file (the header ends before its {what})")
    try:
        return raw.decode("ascii").strip()
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a PFM file (its {what} is not ASCII)") from None


def read_pfm(path) -> np.ndarray:
    """``(H, W)`` (``Pf``) or ``(H, W, 3)`` (``PF``) float32, top row first; ValueError naming the file otherwise."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist")
    with open(path, "rb") as f:
        ident = _line(f, path, "identifier")
        if ident not in ("Pf", "PF"):
            raise ValueError(f"{path}: not a PFM file (identifier {ident[:8]!r}, expected 'Pf' or 'PF')")
        dims = _line(f, path, "size").split()
        try:
            W, H = (int(v) for v in dims)
        except ValueError:
            raise ValueError(f"{path}: PFM size line {' '.join(dims)!r} is not 'width height'") from None
        if W <= 0 or H <= 0:
            raise ValueError(f"{path}: PFM size {W}x{H} must be positive")
        try:
            scale = float(_line(f, path, "scale"))
        except ValueError:
            raise ValueError(f"{path}: PFM scale is not a number") from None
        if scale == 0 or not np.isfinite(scale):
            raise ValueError(f"{path}: PFM scale must be a non-zero number (its sign is the byte order), got {scale}")
        C = 3 if ident == "PF" else 1
        data = np.frombuffer(f.read(), dtype="<f4" if scale < 0 else ">f4")
    if data.size != W * H * C:
        raise ValueError(f"{path}: PFM holds {data.size} samples, its header says {W}x{H}x{C} = {W * H * C}")
    img = data.reshape(H, W, C)[::-1].astype(np.float32) * np.float32(abs(scale))
    return img[..., 0] if C == 1 else img


def write_pfm(path, image) -> None:
    """Write ``(H, W)`` or ``(H, W, 3)`` float32 as little-endian PFM (scale -1, rows bottom-up), atomically."""
    from lfbench.core.atomic import atomic_file

    a = np.asarray(image, dtype=np.float32)
    if a.ndim == 3 and a.shape[-1] == 1:
        a = a[..., 0]
    if a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[-1] != 3) or a.size == 0:
        raise ValueError(f"write_pfm: image must be (H, W) or (H, W, 3), got {a.shape}")
    H, W = a.shape[:2]
    head = f"{'PF' if a.ndim == 3 else 'Pf'}\n{W} {H}\n-1\n".encode("ascii")
    with atomic_file(Path(path), "wb") as f:
        f.write(head + np.ascontiguousarray(a[::-1]).astype("<f4").tobytes())
