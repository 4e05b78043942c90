"""What FDL's build needs in memory, counted before anything is allocated.

:func:`working_memory_bytes` is the peak of :func:`.layers.build_layers` (stage
by stage); :func:`check_memory` refuses a build or a calibration whose peak
exceeds the memory available; :func:`solve_block_rows` sizes the frequency
blocks of the solve (the toolbox's ``freqBlockSz`` loop of ``ComputeFDL_cpu.m``)
so that each fits ``max_block_bytes``; :func:`min_block_bytes` is the smallest
``max_block_bytes`` the blocks can honour, which :func:`check_block_bytes` enforces.
"""

from __future__ import annotations

import numpy as np

from lfbench.core.memory import available_bytes
from lfbench.ops import jit

from .params import FDLParams
from .spectra import Frame, fft_bytes_per_view, fft_chunk

__all__ = ["GRAMS", "TABLE_CHUNK", "MIN_CALIBRATION_FREQUENCIES", "block_bytes_per_frequency",
           "calibration_bytes_per_frequency", "solve_block_rows", "working_memory_bytes", "min_block_bytes",
           "check_block_bytes", "check_memory"]

#: The paths of the solve: a real separable Gram (views symmetric about their mean on a
#: rectangular grid), a complex separable one (rectangular grid), any positions.
GRAMS = ("real", "complex", "general")
#: Elements of one float64 phase chunk of the phase tables of A^H (4 MiB).
TABLE_CHUNK = 2**19
#: Frequencies of the smallest block of the calibration's numpy fit (its reference, and its path for a grid
#: that is not symmetric about its centre).  Measured (5x5 views of 32^2, 20 layers, ``LFBENCH_JIT=0``): one
#: batch of 4096 frequencies takes 9.5 s at 1 frequency a block, 0.63 s at 8, 0.15 s at 32, 0.056 s at 128
#: and 0.069 s in one block: from 128 on the per-call cost no longer shows.
MIN_CALIBRATION_FREQUENCIES = 128


def block_bytes_per_frequency(n_views: int, n_layers: int, n_channels: int, gram: str = "real") -> int:
    """Peak bytes per frequency (per solved row x column) of one block of the solve.

    The largest of the stages of :func:`.solve.solve_rows_real` and
    :func:`.solve.solve_rows_complex`, every array alive at that stage counted (N
    views, K layers, C channels):

    * ``"real"`` (views symmetric about the origin on a rectangular grid; a
      block row is solved with its mirror row): real Gram G 8KK and the
      right-hand sides b (4C real columns) 32KC held throughout; while b is
      filled, A^H (K x N complex64) 8KN, the mirror rows' copy of the spectra
      8NC and A^H V 8KC; during the solve, the solution 32KC.
    * ``"complex"`` (rectangular grid, not symmetric): A^H 8KN and A^H V 8KC;
      then G complex128 16KK with A^H V in complex64 and complex128 24KC; during
      the solve G, A^H V in complex128 and the solution 32KC.
    * ``"general"`` (any positions): A^H 8KN with its real and imaginary parts in
      float64 16KN and A^H V 8KC; then the parts, the Gram's real and imaginary
      parts and a product 24KK; then those and G 32KK; the solve as ``"complex"``.

    Not per frequency: NumPy's casting buffers (``np.getbufsize()`` elements of
    source and destination), counted once per block by :func:`working_memory_bytes`.
    """
    N, K, C = int(n_views), int(n_layers), int(n_channels)
    if gram == "real":
        return 8 * K * K + 32 * K * C + max(8 * K * N + 8 * N * C + 8 * K * C, 32 * K * C)
    if gram == "complex":
        return max(8 * K * N + 8 * K * C, 16 * K * K + 32 * K * C)
    if gram == "general":
        return max(24 * K * N + 8 * K * C, 16 * K * N + 8 * K * C + 24 * K * K, 32 * K * K + 8 * K * C, 16 * K * K + 32 * K * C)
    raise ValueError(f"gram must be one of {GRAMS}, got {gram!r}")


def calibration_bytes_per_frequency(S: int, T: int, n_layers: int, separable: bool) -> int:
    """Bytes per frequency of a block of the calibration's numpy fit (:func:`.calibration._fit_grid` on a
    rectangular grid of S x T views, `separable`, else :func:`.calibration._fit_general`), generously:
    ``64 ((S + T) K + N)`` or ``64 N K``, plus ``48 K^2`` for its Gram and factor."""
    N, K = S * T, int(n_layers)
    return 64 * ((S + T) * K + N if separable else N * K) + 48 * K * K


def solve_block_rows(n_rows: int, n_cols: int, n_views: int, n_layers: int, n_channels: int, max_bytes: int, gram: str = "real") -> int:
    """Rows of the half spectrum solved at once so that a block's arrays fit `max_bytes`.

    ``rows * n_cols * block_bytes_per_frequency(...) <= max_bytes``, at least
    one row and at most `n_rows`.  For ``gram="real"`` a row is solved with its
    mirror row and `n_rows` counts the rows wy >= 0 only.
    """
    per_freq = block_bytes_per_frequency(n_views, n_layers, n_channels, gram)
    rows = max_bytes // max(1, per_freq * n_cols)
    return int(min(n_rows, max(1, rows)))


def working_memory_bytes(S: int, T: int, H: int, W: int, n_layers: int, n_channels: int = 3, params: FDLParams | None = None, gram: str | None = None) -> int:
    """Peak bytes that :func:`.layers.build_layers` allocates (the layers it returns included).

    Included: the view spectra ``Hp Wr N C`` complex64, the layers ``Hp Wr K C``
    complex64 (the result), the phase tables of A^H ``(Hp + Wr) K N`` complex64,
    the separable Gram factors ``(Hp + Wr) K K`` complex128 (float64 for a real Gram) and
    their building chunks (for a real Gram solved compiled, its copies of Gx and ExH,
    ``Wr K (K + N)`` 8-byte values), one solve block per worker (:func:`block_bytes_per_frequency`, plus
    NumPy's casting buffers), and in the FFT stage the taper and one chunk of
    padded views, their spectra and (sRGB) the encoding's temporaries.  The
    stages do not overlap, so the peak is the largest of their sums.
    Excluded: the input views themselves (the caller's, float32: a different
    dtype adds one float32 copy), the light field's disparity and depth arrays,
    the interpreter and libraries, and the per-matrix scratch of LAPACK and
    pocketfft (kilobytes).  `gram` None takes the largest of the three paths.

    tests/test_fdl.py holds it to tracemalloc's peak of the build.  17x17 views
    of 1024^2 with 20 layers and the default parameters: 4.37 GiB, which with
    the 3.39 GiB float32 input is 7.76 GiB, under 8 GiB.
    """
    p = params or FDLParams()
    N, K, C = S * T, n_layers, n_channels
    frame = Frame.padded(H, W, p.pad)
    Hp, Wp, Wr = frame.Hp, frame.Wp, frame.Wr
    spectra = Hp * Wr * N * C * 8
    layers = Hp * Wr * K * C * 8
    tables = (Hp + Wr) * K * N * 8
    table_chunk = 2 * 8 * min(max(Hp, Wr) * K * N, max(TABLE_CHUNK, K * N))  # phase + cos/sin
    gram_tables = (Hp + Wr) * K * K * 16
    gram_chunk = 2 * 8 * max(Hp, Wr) * K * K
    chunk = fft_chunk(N, frame, C, p)
    taper = 12 * Hp * Wp if p.window == "hann" else 0  # float32 taper, built in float64
    fft = taper + chunk * fft_bytes_per_view(frame, C, p)
    cast = 32 * np.getbufsize()  # NumPy's casting buffers (<= 16 + 16 bytes an element)
    solve = 0
    for g in GRAMS if gram is None else (gram,):
        n_rows = Hp // 2 + 1 if g == "real" else Hp
        rows = solve_block_rows(n_rows, Wr, N, K, C, p.max_block_bytes // p.workers, g)
        # + the block's rows of the phase table EyH[rows], a temporary of the A^H product
        per_worker = rows * Wr * block_bytes_per_frequency(N, K, C, g) + rows * K * N * 8 + cast
        blocks = min(p.workers, -(-n_rows // rows)) * per_worker
        # the separable Gram factors (float64 for a real Gram: their cosines only)
        gt = {"general": 0, "real": gram_tables // 2}.get(g, gram_tables)
        # the compiled real solve's copies of Gx and ExH with the column last (solve.lane_tables)
        lanes = Wr * K * (K + N) * 8 if g == "real" and jit.enabled() else 0
        solve = max(solve, table_chunk, gt + gram_chunk * (g != "general"), gt + lanes + layers + blocks)
    return int(spectra + max(fft, tables + solve))


def check_memory(S: int, T: int, H: int, W: int, K: int, C: int, params: FDLParams) -> None:
    """ValueError, before anything is allocated, when :func:`working_memory_bytes` exceeds the available memory."""
    need = working_memory_bytes(S, T, H, W, K, C, params)
    avail = available_bytes()
    if avail is not None and need > avail:
        gib = 2.0**30
        raise ValueError(
            f"fdl: {K} layers (n_layers / layers) of {S}x{T} views of {H}x{W} px with pad={params.pad} and "
            f"max_block_bytes={params.max_block_bytes} need about {need / gib:.3g} GiB of working memory, but only "
            f"{avail / gib:.3g} GiB is available; use fewer layers, smaller blocks or a smaller light field"
        )


def min_block_bytes(shape: tuple, n_layers: int, params: FDLParams, gram: str, calibrates: bool) -> tuple[int, str]:
    """The smallest ``max_block_bytes`` FDL's blocks can honour for views of `shape` ``(S, T, H, W, C)``, and
    the block that sets it (a phrase).

    A block is never smaller than, whichever is largest:

    * in the solve (:func:`solve_block_rows`, each worker a block of ``max_block_bytes / workers``): one row of
      the half spectrum, Wr frequencies of :func:`block_bytes_per_frequency` for the path `gram`, per worker;
    * in the FFT stage (:func:`.spectra.fft_chunk`): one view padded and transformed (:func:`.spectra.fft_bytes_per_view`);
    * where the layers are calibrated (`calibrates`): :data:`MIN_CALIBRATION_FREQUENCIES` frequencies of
      :func:`calibration_bytes_per_frequency`, below which the numpy fit's cost per call dominates.

    A smaller bound would be exceeded (the solve and the FFT round up to one row and one view) or, in the
    calibration, run for minutes (one frequency a call); :func:`check_block_bytes` refuses it.
    """
    S, T, H, W, C = (int(v) for v in shape)
    K = int(n_layers)
    frame = Frame.padded(H, W, params.pad)
    blocks = {
        f"one row of the half spectrum ({frame.Wr} frequencies) per worker of the solve":
            params.workers * frame.Wr * block_bytes_per_frequency(S * T, K, C, gram),
        f"one view padded to {frame.Hp}x{frame.Wp} px and transformed": fft_bytes_per_view(frame, C, params),
    }
    if calibrates:
        blocks[f"{MIN_CALIBRATION_FREQUENCIES} frequencies of the calibration's fit"] = (
            MIN_CALIBRATION_FREQUENCIES * calibration_bytes_per_frequency(S, T, K, gram != "general"))
    why = max(blocks, key=blocks.get)
    return int(blocks[why]), why


def check_block_bytes(shape: tuple, n_layers: int, params: FDLParams, gram: str, calibrates: bool) -> None:
    """ValueError naming ``max_block_bytes`` when it is below :func:`min_block_bytes`, before any work."""
    need, why = min_block_bytes(shape, n_layers, params, gram, calibrates)
    if params.max_block_bytes < need:
        S, T, H, W, _ = shape
        raise ValueError(
            f"fdl: max_block_bytes={params.max_block_bytes} is below {need}, the smallest block for {S}x{T} views of "
            f"{H}x{W} px, {n_layers} layers and workers={params.workers}: {why} (FDL's blocks cannot be smaller); "
            f"pass max_block_bytes >= {need}"
        )
