"""Pupil -> focal-plane propagation (eq. 2), by FFT where the sampling allows, else by MFT.

The focal field is ``E(u) = sum_n a(x_n) exp(-i 2 pi u x_n)`` with ``u = x' / (lambda F)``,
pupil origin on index ``n // 2`` and the optical axis on a chosen (possibly fractional)
detector position.  The intensity is normalised so that, when the detector catches the whole
field, ``sum(I) = sum(|a|^2)`` (Parseval): a pupil pixel that transmits fully contributes one
unit of energy.

An FFT of size ``n`` lands on the detector pixels only when the pupil pixel equals
``lambda F / (n p)``; any other scale (another wavelength of a polychromatic source, a coarser
pupil sampling, a small detector window) uses the matrix Fourier transform over the bounding
box of the pupil support, which costs ``O(n_det * support)`` instead of ``O(n^2 log n)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.fft as sfft

from tiwfs.optics.propagation.fft_blocks import fft_block
from tiwfs.optics.propagation.threads import run_shares, thread_count


def support_slices(amplitude: np.ndarray) -> tuple[slice, slice]:
    """Row and column slices of the bounding box of the non-zero pupil amplitude."""
    rows = np.flatnonzero(amplitude.any(axis=1))
    cols = np.flatnonzero(amplitude.any(axis=0))
    if rows.size == 0:
        raise ValueError("the pupil is empty: no pixel has a non-zero amplitude")
    return slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1)


def lit_runs(lit: np.ndarray) -> list[slice]:
    """The runs of consecutive ``True`` entries of the 1-D boolean ``lit``, as slices."""
    edges = np.diff(np.concatenate(([0], lit.astype(np.int8), [0])))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [slice(int(a), int(b)) for a, b in zip(starts, stops, strict=True)]


def even_blocks(count: int, parts: int) -> list[slice]:
    """``range(count)`` cut into at most ``parts`` consecutive blocks of near-equal size."""
    edges = np.linspace(0, count, min(parts, count) + 1).round().astype(int)
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]


#: Detector pixels a thread of the FFT path must have to be worth its hand-off: measured on
#: the 2-core development machine, 128^2 to 512^2 frames were 1.1-1.4x slower on two threads
#: than on one, 1024^2 frames 1.4x faster.
PIXELS_PER_THREAD = 1 << 19

#: Rows of the row pass transformed at a time by each thread: 64 rows of a 1024-pixel detector
#: are 512 KiB in single precision, within a core's L2 cache.
ROW_CHUNK = 64


class FocalPropagator:
    """Propagates pupil fields of one support and scale to one detector.

    Parameters
    ----------
    pupil_shape : tuple of int
        Shape ``(n, n)`` of the pupil array, origin on index ``n // 2``.
    pupil_pixel : float
        Pupil sample spacing (m).
    wavelength, focal_length : float
        Wavelength and focal length (m), setting the scale ``u = x' / (lambda F)``.
    detector_shape : tuple of int
        Detector size ``(ny, nx)``.
    pixel_pitch : float
        Detector pitch (m).
    optical_axis : tuple of float, optional
        0-based ``(y, x)`` detector position of the optical axis; default ``(ny//2, nx//2)``.
    support : tuple of slice, optional
        Bounding box of the non-zero pupil field (rows, columns); default the whole array.
        Rows outside it are skipped by the FFT and columns by the MFT.
    workers : int
        Threads of the FFT path's passes, read as ``scipy.fft`` reads them (-1: every core),
        at most one per :data:`PIXELS_PER_THREAD` detector pixels: the lit columns and then
        the rows are dealt to them, each thread squaring the rows it transformed
        (:mod:`tiwfs.optics.propagation.threads`); the frame is the same to the bit for any
        count.
    dtype : numpy dtype
        Complex type of the transform.  Single precision (the default) halves the cost; its
        rounding (~1e-7 of the peak) is far below any detector noise.
    """

    def __init__(
        self,
        pupil_shape: tuple[int, int],
        pupil_pixel: float,
        wavelength: float,
        focal_length: float,
        detector_shape: tuple[int, int],
        pixel_pitch: float,
        optical_axis: tuple[float, float] | None = None,
        support: tuple[slice, slice] | None = None,
        workers: int = -1,
        dtype: np.dtype = np.complex64,
    ) -> None:
        self.dtype = np.dtype(dtype)
        self.detector_shape = tuple(detector_shape)
        self.workers = workers
        # The threads' shares of the row pass, and of the column pass by lit-column pattern;
        # a small frame is faster on one thread than its hand-offs to the pool.
        pixels = self.detector_shape[0] * self.detector_shape[1]
        self.threads = min(thread_count(workers), max(1, pixels // PIXELS_PER_THREAD))
        self._row_shares = even_blocks(self.detector_shape[0], self.threads)
        self._lit: dict[bytes, LitColumns] = {}
        ny, nx = pupil_shape
        if optical_axis is None:
            optical_axis = (self.detector_shape[0] // 2, self.detector_shape[1] // 2)
        axis = tuple(float(v) for v in optical_axis)
        self.rows, self.cols = support or (slice(0, ny), slice(0, nx))
        # Dimensionless product pupil pixel x focal pixel / (lambda F): 1/n for an exact FFT.
        scale = pupil_pixel * pixel_pitch / (wavelength * focal_length)
        self.energy_factor = scale**2
        self.uses_fft = (
            ny == nx
            and self.detector_shape == tuple(pupil_shape)
            and math.isclose(scale * nx, 1.0, rel_tol=1e-9)
        )
        y_index = np.arange(ny)[self.rows]
        x_index = np.arange(nx)[self.cols]
        if self.uses_fft:
            # A ramp exp(+2 pi i c n / N) puts the optical axis on detector index c; the output
            # phase factor that a centred pupil origin would add cancels in the intensity.
            ramp_y = np.exp(2j * np.pi * axis[0] * y_index / ny)[:, None]
            ramp_x = np.exp(2j * np.pi * axis[1] * x_index / nx)[None, :]
            self.ramp = (ramp_y * ramp_x).astype(self.dtype)
            # The phase that the centred pupil origin adds to eq. 2; intensities do not need it.
            self.origin_phase_y = np.exp(2j * np.pi * (np.arange(ny) - axis[0]) * (ny // 2) / ny)
            self.origin_phase_x = np.exp(2j * np.pi * (np.arange(nx) - axis[1]) * (nx // 2) / nx)
        else:
            u = (np.arange(self.detector_shape[0]) - axis[0]) * scale
            v = (np.arange(self.detector_shape[1]) - axis[1]) * scale
            self.mft_y = np.exp(-2j * np.pi * np.outer(u, y_index - ny // 2)).astype(self.dtype)
            self.mft_x = np.exp(-2j * np.pi * np.outer(x_index - nx // 2, v)).astype(self.dtype)

    def field(self, pupil_field: np.ndarray) -> np.ndarray:
        """Complex focal field of eq. 2 (unnormalised sum) of a full-grid pupil field."""
        cropped = pupil_field[self.rows, self.cols].astype(self.dtype, copy=False)
        if not self.uses_fft:
            return self._mft(cropped)
        transformed, lit = self._column_pass(cropped)
        partial = np.zeros(self.detector_shape, dtype=self.dtype)
        for compact, columns in lit.placement:
            partial[:, columns] = transformed[:, compact]
        focal = sfft.fft(partial, axis=1, workers=self.workers, overwrite_x=True)
        focal *= self.origin_phase_y[:, None]
        focal *= self.origin_phase_x[None, :]
        return focal

    def _mft(self, cropped: np.ndarray) -> np.ndarray:
        """Focal field of the support-box field by the two matrix products."""
        # The cheaper association of the two products: a support box wider than tall (the
        # arms side by side) costs about half with its rows transformed first.
        (rows, cols), ny, nx = cropped.shape, self.mft_y.shape[0], self.mft_x.shape[1]
        if rows * cols * nx + ny * rows * nx < ny * rows * cols + ny * cols * nx:
            return self.mft_y @ (cropped @ self.mft_x)
        return self.mft_y @ cropped @ self.mft_x

    def _column_pass(
        self, cropped: np.ndarray, scale: float = 1.0
    ) -> tuple[np.ndarray, LitColumns]:
        """The box's lit columns with the axis ramp, times ``scale``, zero-padded to the
        detector's height and transformed, side by side (``(ny, lit)``), and where they go
        on the detector (:class:`LitColumns`).

        The first pass of a pruned 2-D transform: the dark columns (the gap between the two
        arms) stay zero and are skipped; the rows follow (:meth:`intensity`), ending on the
        contiguous axis, which costs about a third less than ending on the strided one
        (benchmarks/bench_forward.py).  The lit columns are dealt to the threads.
        """
        lit = self._lit_columns(cropped.any(axis=0))
        ny = self.detector_shape[0]
        transformed = np.empty((ny, lit.indices.size), dtype=self.dtype)
        # Kept per frame: a scaled ramp made once changed the last bit of 10 % of the products
        # (numpy's vector loop splits its arrays by their alignment), and so the frames' bits.
        placed = (cropped * (self.ramp * self.dtype.type(scale)))[:, lit.indices]

        def transform(share: slice) -> None:
            # This thread's block (another frame may have left its rows elsewhere), the
            # share's lit columns zero-padded to the detector's height, transformed and
            # copied out for the row pass.
            block, fft = fft_block((ny, share.stop - share.start), 0, self.dtype)
            block[...] = 0
            block[self.rows] = placed[:, share]
            transformed[:, share] = fft()

        run_shares(transform, lit.shares)
        return transformed, lit

    def _lit_columns(self, lit: np.ndarray) -> LitColumns:
        """:class:`LitColumns` of the box's ``lit`` mask, kept by pattern (the arms' columns
        rarely change from frame to frame)."""
        key = lit.tobytes()
        if key not in self._lit:
            self._lit[key] = LitColumns.of(lit, self.cols.start or 0, self.threads)
        return self._lit[key]

    def intensity(self, cropped: np.ndarray) -> np.ndarray:
        """Focal intensity of the support-box field, normalised so that ``sum(I) = sum(|a|^2)``
        for a detector that catches the whole field."""
        cropped = cropped.astype(self.dtype, copy=False)
        if not self.uses_fft:
            intensity = np.abs(self._mft(cropped))
            intensity *= intensity
            intensity *= self.energy_factor
            return intensity
        # The FFT path scales the small support box rather than the whole detector.
        transformed, lit = self._column_pass(cropped, math.sqrt(self.energy_factor))
        intensity = np.empty(self.detector_shape, dtype=transformed.real.dtype)
        width = self.detector_shape[1]

        def rows(share: slice) -> None:
            # A few rows at a time in a block that stays in cache, squared as soon as they
            # are transformed: the detector-size complex array is never made.  The block is
            # this thread's (fft_blocks): zeroed once here, its lit columns rewritten per chunk.
            zeroed = set()
            for start in range(share.start, share.stop, ROW_CHUNK):
                chunk = slice(start, min(start + ROW_CHUNK, share.stop))
                block, transform = fft_block((chunk.stop - chunk.start, width), 1, self.dtype)
                if id(block) not in zeroed:
                    block[...] = 0
                    zeroed.add(id(block))
                for compact, columns in lit.placement:
                    block[:, columns] = transformed[chunk, compact]
                np.abs(transform(), out=intensity[chunk])
                np.square(intensity[chunk], out=intensity[chunk])

        run_shares(rows, self._row_shares)
        return intensity


@dataclass(frozen=True)
class LitColumns:
    """The lit columns of a support box: ``indices`` in the box; ``placement``, pairs of
    slices ``(compact, columns)``: each run of them side by side in the compact array, and on
    the detector; ``shares``, the compact array's columns dealt to the threads."""

    indices: np.ndarray
    placement: tuple[tuple[slice, slice], ...]
    shares: tuple[slice, ...]

    @classmethod
    def of(cls, lit: np.ndarray, offset: int, threads: int = 1) -> LitColumns:
        """Of the box's boolean ``lit`` mask, the box's first column on ``offset``, for
        ``threads`` threads."""
        placement, start = [], 0
        for run in lit_runs(lit):
            width = run.stop - run.start
            placement.append(
                (slice(start, start + width), slice(offset + run.start, offset + run.stop))
            )
            start += width
        return cls(np.flatnonzero(lit), tuple(placement), tuple(even_blocks(start, threads)))
