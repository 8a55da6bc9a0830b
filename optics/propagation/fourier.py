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

import numpy as np
import scipy.fft as sfft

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


def share_runs(runs: list[slice], parts: int) -> list[list[slice]]:
    """The columns of ``runs`` (slices of increasing, disjoint indices) dealt into at most
    ``parts`` shares of near-equal column counts, each a list of slices, in order."""
    columns = np.concatenate([np.arange(r.start, r.stop) for r in runs])
    shares = []
    for block in even_blocks(columns.size, parts):
        taken = columns[block]
        # Runs of consecutive indices within this share (a share may span the gap).
        breaks = np.flatnonzero(np.diff(taken) != 1) + 1
        pieces = np.split(taken, breaks)
        shares.append([slice(int(p[0]), int(p[-1]) + 1) for p in pieces])
    return shares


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
        Threads of the FFT path's passes, read as ``scipy.fft`` reads them (-1: every core):
        the lit columns and then the rows are dealt to them, each thread squaring the rows it
        transformed (:mod:`tiwfs.optics.propagation.threads`); the frame is the same to the
        bit for any count.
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
        # The threads' shares of the row pass, and of the column pass by lit-column pattern.
        self._row_shares = even_blocks(self.detector_shape[0], thread_count(workers))
        self._shares: dict[bytes, list[list[slice]]] = {}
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
        focal = sfft.fft(self._column_pass(cropped), axis=1, workers=self.workers)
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

    def _column_pass(self, cropped: np.ndarray, scale: float = 1.0) -> np.ndarray:
        """The detector-size array whose row transforms are the focal field (up to a phase
        factor), times ``scale``: the support box placed with its axis ramp, its lit columns
        transformed.

        A pruned 2-D transform: the box's lit columns first (zero columns stay zero: the
        gap between the two arms is skipped), then every row, contiguous in memory (ending
        on the contiguous axis costs about a third less than ending on the strided one:
        benchmarks/bench_forward.py).  The lit columns are dealt to the threads.
        """
        partial = np.zeros(self.detector_shape, dtype=self.dtype)
        placed = cropped * (self.ramp * self.dtype.type(scale))

        def transform(share: list[slice]) -> None:
            for box in share:
                columns = slice(offset + box.start, offset + box.stop)
                partial[self.rows, columns] = placed[:, box]
                partial[:, columns] = sfft.fft(partial[:, columns], axis=0, workers=1)

        offset = self.cols.start or 0
        run_shares(transform, self._column_shares(cropped.any(axis=0)))
        return partial

    def _column_shares(self, lit: np.ndarray) -> list[list[slice]]:
        """The threads' shares of the box's ``lit`` columns (box indices), kept by pattern:
        the arms' columns rarely change from frame to frame."""
        key = lit.tobytes()
        if key not in self._shares:
            self._shares[key] = share_runs(lit_runs(lit), thread_count(self.workers))
        return self._shares[key]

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
        partial = self._column_pass(cropped, math.sqrt(self.energy_factor))
        intensity = np.empty(self.detector_shape, dtype=partial.real.dtype)

        def rows(share: slice) -> None:
            # Each thread squares the rows it transformed: |E|^2 runs on every core too.
            focal = sfft.fft(partial[share], axis=1, workers=1, overwrite_x=True)
            np.abs(focal, out=intensity[share])
            np.square(intensity[share], out=intensity[share])

        run_shares(rows, self._row_shares)
        return intensity
