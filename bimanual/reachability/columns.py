"""A map's bits per orientation bin: voxel columns packed 64 voxels to a word along z.

A map stores, per voxel, the bits of its orientation bins (``ReachabilityMap.reached``, the
layout of :mod:`bimanual.reachability.bits`). Fusion (Sundaram et al. Alg. 3, 4) works the other way round: per
orientation bin, the AND of map 1's voxels with map 2's voxels shifted by a whole number of
voxels. :class:`BinColumns` holds the same bits transposed, ``words`` (bins, nx, ny, W) uint64
with voxel iz in bit iz & 63 of word iz >> 6, so that a shift along x or y is an index offset
and a shift along z a shift of the words' bits: the AND of a whole bin is nx ny W word
operations, and nothing is unpacked to a byte per cell.
"""

from __future__ import annotations

import ctypes
import functools
import mmap
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit, prange
from numba.cpython.unsafe.numbers import leading_zeros, trailing_zeros

from bimanual.reachability.bits import bin_of, empty_bits, set_cell


def _cache_path(source: Path) -> Path:
    stat = source.stat()
    return source.with_name(f"{source.name}.{stat.st_size}-{stat.st_mtime_ns}.columns.npy")


def _write_cache(cache: Path, source: Path, words: np.ndarray) -> None:
    """Store the columns (atomically), dropping those of earlier versions of the map file; a
    folder that cannot be written only costs the next use the transposition."""
    partial = cache.with_name(cache.name + f".{os.getpid()}.partial")
    try:
        with open(partial, "wb") as handle:
            np.save(handle, words)
        os.replace(partial, cache)
        for old in cache.parent.glob(f"{source.name}.*.columns.npy"):
            if old != cache:
                old.unlink(missing_ok=True)
    except OSError:
        partial.unlink(missing_ok=True)


@dataclass(frozen=True)
class BinColumns:
    """Attributes:
        words: (bins, nx, ny, W) uint64, W = ceil(nz / 64).
        shape: (nx, ny, nz) of the map's grid.
    """

    words: np.ndarray
    shape: tuple[int, int, int]

    @classmethod
    def of(cls, reachability) -> "BinColumns":
        """The columns of a map (ReachabilityMap). A map read from a file (``source``) keeps
        its columns beside it, ``<file>.<size>-<mtime>.columns.npy``, so that later uses map
        them from disk (numpy memmap) instead of transposing the bits again."""
        nx, ny, nz = (int(v) for v in reachability.grid.shape)
        shape = (reachability.bins.count, nx, ny, (nz + 63) // 64)
        source = reachability.source
        cache = _cache_path(Path(source)) if source is not None and Path(source).exists() else None
        if cache is not None and cache.exists():
            try:
                words = np.load(cache, mmap_mode="r")
                if words.shape == shape and words.dtype == np.uint64:
                    return cls(words, (nx, ny, nz))
            except (OSError, ValueError):
                pass                                  # unreadable: transpose again and rewrite it
        words = np.zeros(shape, dtype=np.uint64)
        _transpose(reachability.reached, nx, ny, nz, words)
        if cache is not None:
            _write_cache(cache, Path(source), words)
        return cls(words, (nx, ny, nz))

    def index(self, stream: bool = False) -> "ColumnIndex":
        """Where the columns hold reached cells, bin by bin (:class:`ColumnIndex`), found in one
        pass; with ``stream``, the pages of a memory-mapped map are given back as it passes
        (:func:`release_pages`)."""
        bins, nx, ny, width = self.words.shape
        index = ColumnIndex(np.zeros((bins, nx, (ny + 63) // 64), dtype=np.uint64),
                            np.zeros((bins, 2), dtype=np.int64), np.zeros((bins, width), dtype=np.uint64))
        for start, stop in bin_chunks(bins, stream):
            _index_bins(self.words[start:stop], index.rows[start:stop], index.x_ranges[start:stop],
                        index.z_levels[start:stop])
            if stream:
                release_pages(self.words, start, stop)
        return index

    @property
    def bins(self) -> int:
        return len(self.words)

    def voxels(self, columns: np.ndarray) -> np.ndarray:
        """(nx ny nz,) bool in the map's voxel order, of columns (nx, ny, W) uint64."""
        nx, ny, nz = self.shape
        bits = np.unpackbits(np.ascontiguousarray(columns).view(np.uint8).reshape(nx, ny, -1), axis=2,
                             bitorder="little")
        return bits[:, :, :nz].astype(bool).reshape(-1)

    def to_reached(self, words: np.ndarray) -> np.ndarray:
        """The map layout (voxels, ceil(bins / 8)) uint8 of per-bin columns (bins, nx, ny, W)."""
        nx, ny, nz = self.shape
        reached = empty_bits(nx * ny * nz, len(words))
        _untranspose(words, nx, ny, nz, reached)
        return reached


STREAM_BINS = 1024     # bins of a map a streamed pass over its columns keeps resident


def bin_chunks(bins: int, stream: bool) -> list[tuple[int, int]]:
    """The ranges of bins a pass goes through: all at once, or STREAM_BINS at a time."""
    step = STREAM_BINS if stream else max(bins, 1)
    return [(start, min(start + step, bins)) for start in range(0, bins, step)]


def release_pages(words: np.ndarray, start: int = 0, stop: int | None = None) -> None:
    """Give back the resident pages of bins [start, stop) of columns memory-mapped read-only
    from their file (madvise MADV_DONTNEED; the pages wholly inside the range). They are clean
    file pages: a later read maps them again from the page cache, so a pass over a map keeps a
    few bins resident instead of the whole file. Nothing happens to an array in memory (where
    MADV_DONTNEED would drop data) or where madvise is not available."""
    if not (isinstance(words, np.memmap) and words.mode == "r" and hasattr(mmap, "MADV_DONTNEED")):
        return
    stop = len(words) if stop is None else stop
    bin_bytes = words[0].nbytes if len(words) else 0
    first = -(-(words.ctypes.data + start * bin_bytes) // mmap.PAGESIZE) * mmap.PAGESIZE
    last = (words.ctypes.data + stop * bin_bytes) // mmap.PAGESIZE * mmap.PAGESIZE
    if last > first:
        try:
            _libc().madvise(ctypes.c_void_p(first), ctypes.c_size_t(last - first), mmap.MADV_DONTNEED)
        except (OSError, AttributeError):
            pass


@functools.cache
def _libc():
    return ctypes.CDLL(None)


@dataclass(frozen=True)
class ColumnIndex:
    """Where a map's packed columns (:class:`BinColumns`) hold reached cells, per orientation
    bin, so that a fusion reads only the columns both maps fill (:func:`fuse_all_bins`).

    Attributes:
        rows: (bins, nx, ceil(ny / 64)) uint64, bit iy & 63 of word iy >> 6 of row ix set when
            column (ix, iy) holds a reached cell.
        x_ranges: (bins, 2) int64, the rows [first, last + 1) holding any (empty when
            first >= last).
        z_levels: (bins, W) uint64, the OR of the bin's columns: the z levels it reaches.
    """

    rows: np.ndarray
    x_ranges: np.ndarray
    z_levels: np.ndarray


@njit(cache=True, nogil=True, parallel=True)
def _index_bins(words, rows, x_ranges, z_levels):
    """Fill a ColumnIndex's arrays (zeros on entry) for the bins of ``words``."""
    bins, nx, ny, width = words.shape
    for j in prange(bins):
        first, last = nx, 0
        for ix in range(nx):
            for iy in range(ny):
                filled = np.uint64(0)
                for w in range(width):
                    filled |= words[j, ix, iy, w]
                    z_levels[j, w] |= words[j, ix, iy, w]
                if filled:
                    rows[j, ix, iy >> 6] |= np.uint64(1) << np.uint64(iy & 63)
                    first, last = min(first, ix), ix + 1
        x_ranges[j, 0], x_ranges[j, 1] = first, last


@njit(cache=True, nogil=True, parallel=True)
def _transpose(reached, nx, ny, nz, words):
    """words[b, ix, iy, iz >> 6] bit iz & 63 = bit b of voxel (ix, iy, iz)."""
    nbytes = reached.shape[1]
    for ix in prange(nx):
        for iy in range(ny):
            for iz in range(nz):
                voxel = (ix * ny + iy) * nz + iz
                flag = np.uint64(1) << np.uint64(iz & 63)
                word = iz >> 6
                for byte in range(nbytes):
                    value = reached[voxel, byte]
                    if value == 0:
                        continue
                    for bit in range(8):
                        if (value >> bit) & 1:
                            words[bin_of(byte, bit), ix, iy, word] |= flag


@njit(cache=True, nogil=True, parallel=True)
def _untranspose(words, nx, ny, nz, reached):
    for ix in prange(nx):
        for iy in range(ny):
            for iz in range(nz):
                voxel = (ix * ny + iy) * nz + iz
                shift = np.uint64(iz & 63)
                for b in range(words.shape[0]):
                    if (words[b, ix, iy, iz >> 6] >> shift) & np.uint64(1):
                        set_cell(reached, voxel, b)


PAIR_BLOCK = 16      # pairs fused together bin by bin (their occupied columns stay in cache)


@njit(cache=True, nogil=True, inline="always")
def _shifted_word(column, w, sz):
    """Word w of a column (W,) uint64 read from bit 64 w + sz on (zeros beyond its ends)."""
    start = 64 * w + sz
    count = column.shape[0]
    first = start >> 6                       # floor division, also for negative starts
    offset = start & 63
    low = column[first] if 0 <= first < count else np.uint64(0)
    if offset == 0:
        return low
    high = column[first + 1] if 0 <= first + 1 < count else np.uint64(0)
    return (low >> np.uint64(offset)) | (high << np.uint64(64 - offset))


def or_and_shifted(first, second, shift, out) -> None:
    """out (nx1, ny1, W1) |= first (nx1, ny1, W1) AND second (nx2, ny2, W2) shifted: map-1
    voxel (ix, iy, iz) meets map-2 voxel (ix + sx, iy + sy, iz + sz); over first's non-zero
    columns only."""
    xs, ys = (axis.astype(np.int32) for axis in np.nonzero(np.asarray(first).any(axis=2)))
    _or_and_shifted_sparse(first, xs, ys, 0, len(xs), second, np.asarray(shift, dtype=np.int64), out)


@njit(cache=True, nogil=True)
def _or_and_shifted_sparse(first, xs, ys, start, stop, second, shift, out):
    """:func:`or_and_shifted` over the columns (xs, ys)[start:stop] of first (its non-zero ones)."""
    w1 = first.shape[2]
    nx2, ny2, w2 = second.shape
    sx, sy, sz = shift[0], shift[1], shift[2]
    if w1 == 1 and w2 == 1:                  # a column in one word: a plain bit shift
        if sz >= 64 or sz <= -64:
            return
        right, left = np.uint64(max(sz, 0)), np.uint64(max(-sz, 0))
        for e in range(start, stop):
            ix, iy = xs[e], ys[e]
            jx, jy = ix + sx, iy + sy
            if 0 <= jx < nx2 and 0 <= jy < ny2:
                missing = first[ix, iy, 0] & ~out[ix, iy, 0]      # only bits not set yet need map 2
                if missing:
                    out[ix, iy, 0] |= missing & ((second[jx, jy, 0] >> right) << left)
        return
    for e in range(start, stop):
        ix, iy = xs[e], ys[e]
        jx, jy = ix + sx, iy + sy
        if 0 <= jx < nx2 and 0 <= jy < ny2:
            for w in range(w1):
                missing = first[ix, iy, w] & ~out[ix, iy, w]
                if missing:
                    out[ix, iy, w] |= missing & _shifted_word(second[jx, jy], w, sz)


@njit(cache=True, nogil=True)
def _fuse_bin(first, rows_1, x_range_1, z_levels_1, second, rows_2, x_range_2, z_levels_2, shift, out):
    """out (nx1, ny1, W1) |= first (nx1, ny1, W1) AND second (nx2, ny2, W2) shifted (map-1
    voxel (ix, iy, iz) meets map-2 voxel (ix + sx, iy + sy, iz + sz)), one bin of each map
    with its ColumnIndex entries: bins that share no z level are skipped, and in each row of
    voxels only the span between the first and the last column that both maps fill is read."""
    sx, sy, sz = shift[0], shift[1], shift[2]
    common = np.uint64(0)
    for w in range(z_levels_1.shape[0]):
        common |= z_levels_1[w] & _shifted_word(z_levels_2, w, sz)
    if common == 0:
        return
    x_first, x_last = max(x_range_1[0], x_range_2[0] - sx), min(x_range_1[1], x_range_2[1] - sx)
    if first.shape[2] == 1 and second.shape[2] == 1 and rows_1.shape[1] == 1 and rows_2.shape[1] == 1:
        # columns and rows of one word each (nz, ny <= 64): |sz| < 64 as the bins share a level
        if sy >= 64 or sy <= -64:
            return
        right, left = np.uint64(max(sz, 0)), np.uint64(max(-sz, 0))
        row_right, row_left = np.uint64(max(sy, 0)), np.uint64(max(-sy, 0))
        for ix in range(x_first, x_last):
            both = rows_1[ix, 0] & ((rows_2[ix + sx, 0] >> row_right) << row_left)
            if both:
                for iy in range(trailing_zeros(both), 64 - leading_zeros(both)):
                    out[ix, iy, 0] |= first[ix, iy, 0] & ((second[ix + sx, iy + sy, 0] >> right) << left)
        return
    for ix in range(x_first, x_last):
        for word in range(rows_1.shape[1]):
            both = rows_1[ix, word] & _shifted_word(rows_2[ix + sx], word, sy)
            if both == 0:
                continue
            for iy in range(64 * word + trailing_zeros(both), 64 * word + 64 - leading_zeros(both)):
                for w in range(first.shape[2]):
                    out[ix, iy, w] |= first[ix, iy, w] & _shifted_word(second[ix + sx, iy + sy], w, sz)


@njit(cache=True, nogil=True)
def fuse_all_bins(first, rows_1, x_ranges_1, z_levels_1, second, rows_2, x_ranges_2, z_levels_2, second_bins,
                  shifts, occupied, kept, keep):
    """Unconstrained fusion: occupied (nx1, ny1, W1) = OR over the bins j of map 1 of
    first[j] AND second[second_bins[j]] shifted by shifts[j] (3,), each map with its
    ColumnIndex arrays (rows, x_ranges, z_levels) for the same bins as its words; with
    ``keep``, kept[j] is bin j's AND (kept: (bins, nx1, ny1, W1) zeros; else any array)."""
    for j in range(first.shape[0]):
        o = second_bins[j]
        target = kept[j] if keep else occupied
        _fuse_bin(first[j], rows_1[j], x_ranges_1[j], z_levels_1[j], second[o], rows_2[o], x_ranges_2[o],
                  z_levels_2[o], shifts[j], target)
        if keep:
            occupied |= kept[j]


@njit(cache=True, nogil=True)
def _count_bits(words):
    total = 0
    for value in words.ravel():
        while value:
            value &= value - np.uint64(1)
            total += 1
    return total


@njit(cache=True, nogil=True, parallel=True)
def fuse_pairs_of_bins(first, second, first_bins, second_bins, shifts, counts):
    """Constrained fusion of P pairs at once: counts[p] = voxels of first[first_bins[p]] AND
    second[second_bins[p]] shifted by shifts[p] (3,)."""
    all_columns = np.arange(first.shape[1] * first.shape[2])
    xs = (all_columns // first.shape[2]).astype(np.int32)
    ys = (all_columns % first.shape[2]).astype(np.int32)
    for p in prange(first_bins.shape[0]):
        occupied = np.zeros(first.shape[1:], dtype=np.uint64)
        _or_and_shifted_sparse(first[first_bins[p]], xs, ys, 0, len(xs), second[second_bins[p]], shifts[p], occupied)
        counts[p] = _count_bits(occupied)


@njit(cache=True, nogil=True, parallel=True)
def fuse_many_bins(first, rows_1, x_ranges_1, z_levels_1, second, rows_2, x_ranges_2, z_levels_2, second_bins,
                   shifts, counts):
    """Unconstrained fusion of P pairs at once: second_bins (P, bins), shifts (P, bins, 3);
    counts[p] = occupied voxels of pair p. Pairs go in blocks of PAIR_BLOCK, bin by bin, so
    each bin of map 1 is read once per block, not once per pair."""
    pairs = second_bins.shape[0]
    blocks = (pairs + PAIR_BLOCK - 1) // PAIR_BLOCK
    for b in prange(blocks):
        first_pair, last_pair = b * PAIR_BLOCK, min(pairs, (b + 1) * PAIR_BLOCK)
        occupied = np.zeros((last_pair - first_pair,) + first.shape[1:], dtype=np.uint64)
        for j in range(first.shape[0]):
            if x_ranges_1[j, 0] >= x_ranges_1[j, 1]:
                continue
            for p in range(first_pair, last_pair):
                o = second_bins[p, j]
                _fuse_bin(first[j], rows_1[j], x_ranges_1[j], z_levels_1[j], second[o], rows_2[o], x_ranges_2[o],
                          z_levels_2[o], shifts[p, j], occupied[p - first_pair])
        for p in range(first_pair, last_pair):
            counts[p] = _count_bits(occupied[p - first_pair])
