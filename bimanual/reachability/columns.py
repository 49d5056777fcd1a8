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

    def sparse(self, stream: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The non-zero columns bin by bin: starts (bins + 1,) into xs, ys (K,) int32, the
        columns (ix, iy) of bin j being those of starts[j]:starts[j + 1]. With ``stream``, the
        pages of a memory-mapped map are given back as the scan passes (:func:`release_pages`)."""
        occupied = np.zeros(self.words.shape[:3], dtype=np.bool_)
        for start, stop in bin_chunks(self.bins, stream):
            _occupied_columns(self.words[start:stop], occupied[start:stop])
            if stream:
                release_pages(self.words, start, stop)
        starts = np.concatenate([[0], np.cumsum(occupied.sum(axis=(1, 2)))]).astype(np.int64)
        ny = self.shape[1]
        columns = (np.flatnonzero(occupied) % (self.shape[0] * ny)).astype(np.int32)   # bin by bin, in order
        return starts, columns // ny, columns % ny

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


@njit(cache=True, nogil=True, parallel=True)
def _occupied_columns(words: np.ndarray, occupied: np.ndarray) -> None:
    """occupied (bins, nx, ny): whether voxel column (ix, iy) of a bin holds a reached cell
    (numpy's any over the words would make a temporary of the whole map)."""
    bins, nx, ny, width = words.shape
    for j in prange(bins):
        for ix in range(nx):
            for iy in range(ny):
                for w in range(width):
                    if words[j, ix, iy, w] != 0:
                        occupied[j, ix, iy] = True
                        break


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
def fuse_all_bins(first, starts, xs, ys, second, second_bins, shifts, occupied, kept, keep):
    """Unconstrained fusion: occupied (nx1, ny1, W1) = OR over the bins j of map 1 of
    first[j] AND second[second_bins[j]] shifted by shifts[j] (3,), over map 1's non-zero
    columns (``starts``, ``xs``, ``ys`` of BinColumns.sparse); with ``keep``, kept[j] is bin j's
    AND (kept: (bins, nx1, ny1, W1) zeros; else any array)."""
    for j in range(first.shape[0]):
        if starts[j] == starts[j + 1]:
            continue
        target = kept[j] if keep else occupied
        _or_and_shifted_sparse(first[j], xs, ys, starts[j], starts[j + 1], second[second_bins[j]], shifts[j], target)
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
def fuse_many_bins(first, starts, xs, ys, second, second_bins, shifts, counts):
    """Unconstrained fusion of P pairs at once: second_bins (P, bins), shifts (P, bins, 3);
    counts[p] = occupied voxels of pair p. Pairs go in blocks of PAIR_BLOCK, bin by bin, so
    each bin of map 1 is read once per block, not once per pair."""
    pairs = second_bins.shape[0]
    blocks = (pairs + PAIR_BLOCK - 1) // PAIR_BLOCK
    for b in prange(blocks):
        first_pair, last_pair = b * PAIR_BLOCK, min(pairs, (b + 1) * PAIR_BLOCK)
        occupied = np.zeros((last_pair - first_pair,) + first.shape[1:], dtype=np.uint64)
        for j in range(first.shape[0]):
            if starts[j] < starts[j + 1]:
                for p in range(first_pair, last_pair):
                    _or_and_shifted_sparse(first[j], xs, ys, starts[j], starts[j + 1], second[second_bins[p, j]],
                                           shifts[p, j], occupied[p - first_pair])
        for p in range(first_pair, last_pair):
            counts[p] = _count_bits(occupied[p - first_pair])
