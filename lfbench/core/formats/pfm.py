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


def _file(path, expected: str) -> Path:
    """``path`` as a :class:`Path` to an existing file; FileNotFoundError, IsADirectoryError or ValueError
    (a NUL byte) naming it and ``expected`` (``"a PFM file"``) otherwise."""
    if "\x00" in str(path):
        raise ValueError(f"{str(path)!r}: contains a NUL byte, expected the path of {expected}")
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{path}: is a folder, expected a file ({expected})")
    if not path.is_file():
        raise FileNotFoundError(f"{path}: does not exist, expected {expected}"
                                + ("" if not path.exists() else " (it is neither a file nor a folder)"))
    return path


def read_pfm(path) -> np.ndarray:
    """``(H, W)`` (``Pf``) or ``(H, W, 3)`` (``PF``) float32, top row first; ValueError naming the file otherwise."""
    path = _file(path, "a PFM file")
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
        raw = f.read()
    need = W * H * C * 4
    if len(raw) != need:
        kind = "truncated PFM" if len(raw) < need else "PFM with trailing bytes"
        raise ValueError(f"{path}: {kind}: header says {W} x {H} x {C} float32 ({need} bytes), "
                         f"file holds {len(raw)} bytes after the header")
    data = np.frombuffer(raw, dtype="<f4" if scale < 0 else ">f4")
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
