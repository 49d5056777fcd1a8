"""A map's bits per orientation bin, transposed and compact: the voxel columns that hold
reached cells, packed 64 voxels to a word along z.

A map stores, per voxel, the bits of its orientation bins (``ReachabilityMap.reached``, the
layout of :mod:`bimanual.reachability.bits`). Fusion (Sundaram et al. Alg. 3, 4) works the
other way round: per orientation bin, the AND of map 1's voxels with map 2's voxels shifted by
a whole number of voxels. :class:`BinColumns` holds the same bits per bin as voxel columns
along z (voxel iz in bit iz & 63 of word iz >> 6) and keeps only the columns that hold a
reached cell (three in ten of Baxter's): per bin and row ix of voxels, a bitmap of its filled
columns iy, and their words in order of bin, ix, iy, so that column (j, ix, iy) is word
``starts[j, ix]`` plus the number of filled columns of row (j, ix) before iy. A shift along x
or y is then an index offset, a shift along z a shift of the words' bits, and the AND of two
bins reads only the columns both fill. Nothing is unpacked to a byte per cell.

Fused results are dense: (nx, ny, W) uint64 per bin, the same columns with every (ix, iy).
"""

from __future__ import annotations

import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit, types
from numba.cpython.unsafe.numbers import trailing_zeros
from numba.extending import intrinsic

from bimanual.files import atomic_output
from bimanual.reachability.bits import bin_of, empty_bits, set_cell
from bimanual.reachability.kernels import SHIFT_BIAS, SHIFT_BITS
from bimanual.threads import in_ranges

_CACHE_ARRAYS = ("words", "starts", "rows", "x_ranges", "z_levels")


def _cache_path(source: Path) -> Path:
    stat = source.stat()
    return source.with_name(f"{source.name}.{stat.st_size}-{stat.st_mtime_ns}.columns.npz")


def _write_cache(cache: Path, source: Path, columns: "BinColumns") -> None:
    """Store the columns (atomically), dropping those of earlier versions of the map file; a
    folder that cannot be written only costs the next use the transposition."""
    try:
        with atomic_output(cache) as partial, open(partial, "wb") as handle:
            np.savez(handle, **{name: getattr(columns, name) for name in _CACHE_ARRAYS})
        _drop_older(cache, source)
    except OSError:
        pass


def _drop_older(cache: Path, source: Path) -> None:
    """Remove the columns of earlier versions of the map file ``source`` (all but ``cache``)."""
    for old in (*cache.parent.glob(f"{source.name}.*.columns.npz"),
                *cache.parent.glob(f"{source.name}.*.columns.npy")):        # the dense layout's
        if old != cache:
            old.unlink(missing_ok=True)


@dataclass(frozen=True)
class BinColumns:
    """Attributes:
        words: (K, W) uint64, the filled columns (W = ceil(nz / 64)), bin by bin, row by row.
        starts: (bins, nx) int64, the index in ``words`` of each row's first filled column.
        rows: (bins, nx, ceil(ny / 64)) uint64, bit iy & 63 of word iy >> 6 of row (j, ix)
            set when column (j, ix, iy) is filled.
        x_ranges: (bins, 2) int64, the rows [first, last + 1) holding any (none when
            first >= last).
        z_levels: (bins, W) uint64, the OR of a bin's columns: the z levels it reaches.
        shape: (nx, ny, nz) of the map's grid.
    """

    words: np.ndarray
    starts: np.ndarray
    rows: np.ndarray
    x_ranges: np.ndarray
    z_levels: np.ndarray
    shape: tuple[int, int, int]

    @classmethod
    def of(cls, reachability) -> "BinColumns":
        """The columns of a map (ReachabilityMap), made once per map object (kept as its
        ``columns``). A map read from a file (``source``) keeps its columns beside it,
        ``<file>.<size>-<mtime>.columns.npz``, so that later uses read them instead of
        transposing the bits again."""
        if reachability.columns is None:
            reachability.columns = cls._of(reachability)
        return reachability.columns

    @classmethod
    def _of(cls, reachability) -> "BinColumns":
        nx, ny, nz = (int(v) for v in reachability.grid.shape)
        bins = reachability.bins.count
        source = reachability.source
        cache = _cache_path(Path(source)) if source is not None and Path(source).exists() else None
        if cache is not None and cache.exists():
            try:
                with np.load(cache) as stored:
                    columns = cls(*(stored[name] for name in _CACHE_ARRAYS), (nx, ny, nz))
                if columns._consistent(bins):
                    return columns
            except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
                pass                                  # unreadable: transpose again and rewrite it
        columns = cls.transposed(reachability.read_bits(), (nx, ny, nz), bins)
        if cache is not None:
            _write_cache(cache, Path(source), columns)
        return columns

    def store_beside(self, source: Path, written: Path | None = None) -> None:
        """Keep these columns beside the map file ``source`` whose bits they are (where
        BinColumns.of reads them); ``written``: the map file they were already stored beside
        (linked, not written again, where the file system allows)."""
        cache = _cache_path(source)
        if written is not None and _cache_path(written).exists():
            try:
                os.link(_cache_path(written), cache)
                _drop_older(cache, source)
                return
            except OSError:
                pass
        _write_cache(cache, source, self)

    @classmethod
    def transposed(cls, reached: np.ndarray, shape: tuple[int, int, int], bins: int) -> "BinColumns":
        """The compact columns of a map's bits (``reached``, the layout of
        :mod:`bimanual.reachability.bits`), in two passes over them: which columns are filled,
        then their words (no dense copy of every column)."""
        nx, ny, nz = (int(v) for v in shape)
        rows = np.zeros((bins, nx, (ny + 63) // 64), dtype=np.uint64)
        words = np.zeros((0, (nz + 63) // 64), dtype=np.uint64)
        starts = np.zeros((bins, nx), dtype=np.int64)
        in_ranges(_transpose_pass, nx, reached, nx, ny, nz, rows, starts, words, False)
        counts = np.zeros(rows.shape[:2], dtype=np.int64)
        in_ranges(_row_counts, rows.shape[0], rows, counts)
        counts = counts.ravel()
        starts = (np.cumsum(counts) - counts).reshape(bins, nx)
        words = np.zeros((int(counts.sum()), words.shape[1]), dtype=np.uint64)
        in_ranges(_transpose_pass, nx, reached, nx, ny, nz, rows, starts, words, True)
        return cls._with_ranges(words, starts, rows, (nx, ny, nz))

    @classmethod
    def from_dense(cls, dense: np.ndarray, shape: tuple[int, int, int]) -> "BinColumns":
        """The compact columns of dense ones, (bins, nx, ny, W) uint64."""
        bins, nx, ny, width = dense.shape
        filled = dense.any(axis=3)                                          # (bins, nx, ny)
        counts = filled.sum(axis=2).ravel()
        starts = (np.cumsum(counts) - counts).reshape(bins, nx).astype(np.int64)
        padded = np.zeros((bins, nx, -(-ny // 64) * 64), dtype=bool)
        padded[..., :ny] = filled
        rows = np.packbits(padded, axis=2, bitorder="little").view(np.uint64)
        return cls._with_ranges(np.ascontiguousarray(dense[filled]), starts, np.ascontiguousarray(rows),
                                tuple(int(v) for v in shape))

    @classmethod
    def _with_ranges(cls, words, starts, rows, shape) -> "BinColumns":
        """The columns of their words, starts and rows, with each bin's x range and z levels."""
        has_row = (rows != 0).any(axis=2)                                   # (bins, nx)
        some = has_row.any(axis=1)
        nx = has_row.shape[1]
        x_ranges = np.stack([np.where(some, has_row.argmax(axis=1), nx),
                             np.where(some, nx - has_row[:, ::-1].argmax(axis=1), 0)], axis=1).astype(np.int64)
        return cls(words, starts, rows, x_ranges, _z_levels(words, starts, len(words)), shape)

    def _consistent(self, bins: int) -> bool:
        nx, ny, nz = self.shape
        width = (nz + 63) // 64
        return (self.words.dtype == self.rows.dtype == self.z_levels.dtype == np.uint64
                and self.words.ndim == 2 and self.words.shape[1] == width
                and self.starts.shape == (bins, nx) and self.rows.shape == (bins, nx, (ny + 63) // 64)
                and self.x_ranges.shape == (bins, 2) and self.z_levels.shape == (bins, width)
                and _count_bits(self.rows) == len(self.words))

    @property
    def arrays(self) -> tuple:
        """(words, starts, rows, x_ranges, z_levels): the form the fusion kernels take."""
        return self.words, self.starts, self.rows, self.x_ranges, self.z_levels

    @property
    def bins(self) -> int:
        return len(self.starts)

    @property
    def column_shape(self) -> tuple[int, int, int]:
        """(nx, ny, W): the shape of one bin's dense columns (a fused result)."""
        return self.shape[0], self.shape[1], self.words.shape[1]

    def dense(self) -> np.ndarray:
        """(bins, nx, ny, W) uint64, every column of every bin."""
        dense = np.zeros((self.bins, *self.column_shape), dtype=np.uint64)
        nx, ny, _ = self.shape
        filled = np.unpackbits(self.rows.view(np.uint8), axis=2, count=ny, bitorder="little").astype(bool)
        dense[filled] = self.words
        return dense

    def voxels(self, columns: np.ndarray) -> np.ndarray:
        """(nx ny nz,) bool in the map's voxel order, of dense columns (nx, ny, W) uint64."""
        nx, ny, nz = self.shape
        bits = np.unpackbits(np.ascontiguousarray(columns).view(np.uint8).reshape(nx, ny, -1), axis=2,
                             bitorder="little")
        return bits[:, :, :nz].astype(bool).reshape(-1)

    def to_reached(self) -> np.ndarray:
        """The map layout (voxels, ceil(bins / 8)) uint8 of these columns."""
        return reached_of_dense(self.dense(), self.shape)


def reached_of_dense(dense: np.ndarray, shape: tuple[int, int, int]) -> np.ndarray:
    """The map layout (voxels, ceil(bins / 8)) uint8 of dense columns (bins, nx, ny, W)."""
    nx, ny, nz = shape
    reached = empty_bits(nx * ny * nz, len(dense))
    in_ranges(_untranspose, nx, dense, nx, ny, nz, reached)
    return reached


@njit(cache=True, nogil=True)
def _transpose_pass(first, last, reached, nx, ny, nz, rows, starts, words, fill):
    """A pass over every cell (bin b of voxel (ix, iy, iz)): without ``fill``, set bit iy of
    rows[b, ix] (column (ix, iy) is filled; rows zero on entry); with it, set bit iz & 63 of
    word iz >> 6 of the column's words (rows and starts complete); for ix in [first, last) of
    nx. Each ix is one thread's (the ranges run on threads), so no two write the same word."""
    nbytes = reached.shape[1]
    for ix in range(first, last):
        for iy in range(ny):
            row_flag = np.uint64(1) << np.uint64(iy & 63)
            for iz in range(nz):
                voxel = (ix * ny + iy) * nz + iz
                flag = np.uint64(1) << np.uint64(iz & 63)
                for byte in range(nbytes):
                    value = reached[voxel, byte]
                    if value == 0:
                        continue
                    for bit in range(8):
                        if (value >> bit) & 1:
                            b = bin_of(byte, bit)
                            if fill:
                                words[_position(starts[b, ix], rows[b, ix], iy), iz >> 6] |= flag
                            else:
                                rows[b, ix, iy >> 6] |= row_flag


@njit(cache=True, nogil=True)
def _row_counts(first, last, rows, counts):
    """counts (bins, nx) int64 of bins [first, last): the filled columns of each row."""
    nx, width = rows.shape[1], rows.shape[2]
    for b in range(first, last):
        for ix in range(nx):
            for w in range(width):
                counts[b, ix] += _popcount(rows[b, ix, w])


@njit(cache=True, nogil=True)
def _z_levels(words, starts, count):
    """(bins, W) the OR of each bin's words (bin b's are starts[b, 0] up to the next bin's)."""
    bins = starts.shape[0]
    levels = np.zeros((bins, words.shape[1]), dtype=np.uint64)
    for b in range(bins):
        last = starts[b + 1, 0] if b + 1 < bins else count
        for k in range(starts[b, 0], last):
            for w in range(words.shape[1]):
                levels[b, w] |= words[k, w]
    return levels


@njit(cache=True, nogil=True)
def _untranspose(first, last, words, nx, ny, nz, reached):
    for ix in range(first, last):
        for iy in range(ny):
            for iz in range(nz):
                voxel = (ix * ny + iy) * nz + iz
                shift = np.uint64(iz & 63)
                for b in range(words.shape[0]):
                    if (words[b, ix, iy, iz >> 6] >> shift) & np.uint64(1):
                        set_cell(reached, voxel, b)


@intrinsic
def _popcount(typingctx, value):
    """The set bits of a uint64 (llvm.ctpop: one instruction)."""
    def codegen(context, builder, signature, arguments):
        return builder.ctpop(arguments[0])
    return types.int64(types.uint64), codegen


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


@njit(cache=True, nogil=True, inline="always")
def _below(bit):
    """The bits below ``bit`` (0..63) set."""
    return (np.uint64(1) << np.uint64(bit)) - np.uint64(1)


@njit(cache=True, nogil=True, inline="always")
def _position(start, row, iy):
    """The index in ``words`` of filled column iy of a row (its first filled column's index
    ``start`` and its bitmap ``row``, (Y,) uint64)."""
    position = start
    for k in range(iy >> 6):
        position += _popcount(row[k])
    return position + _popcount(row[iy >> 6] & _below(iy & 63))


@njit(cache=True, nogil=True)
def _fuse_bin(first, j, second, o, shift, out):
    """out (nx1, ny1, W1) |= bin j of map 1 AND bin o of map 2 shifted by shift (3,): map-1
    voxel (ix, iy, iz) meets map-2 voxel (ix + sx, iy + sy, iz + sz). Maps as
    BinColumns.arrays; bins that share no z level are skipped, and per row of voxels only
    the columns both maps fill are read."""
    words_1, starts_1, rows_1, x_ranges_1, z_levels_1 = first
    words_2, starts_2, rows_2, x_ranges_2, z_levels_2 = second
    sx, sy, sz = shift[0], shift[1], shift[2]
    common = np.uint64(0)
    for w in range(z_levels_1.shape[1]):
        common |= z_levels_1[j, w] & _shifted_word(z_levels_2[o], w, sz)
    if common == 0:
        return
    x_first = max(x_ranges_1[j, 0], x_ranges_2[o, 0] - sx)
    x_last = min(x_ranges_1[j, 1], x_ranges_2[o, 1] - sx)
    if words_1.shape[1] == 1 and words_2.shape[1] == 1 and rows_1.shape[2] == 1 and rows_2.shape[2] == 1:
        # columns and rows of one word each (nz, ny <= 64): |sz| < 64 as the bins share a level
        if sy >= 64 or sy <= -64:
            return
        right, left = np.uint64(max(sz, 0)), np.uint64(max(-sz, 0))
        row_right, row_left = np.uint64(max(sy, 0)), np.uint64(max(-sy, 0))
        for ix in range(x_first, x_last):
            row_1, row_2 = rows_1[j, ix, 0], rows_2[o, ix + sx, 0]
            both = row_1 & ((row_2 >> row_right) << row_left)
            start_1, start_2 = starts_1[j, ix], starts_2[o, ix + sx]
            while both:
                iy = np.int64(trailing_zeros(both))
                word_1 = words_1[start_1 + _popcount(row_1 & _below(iy)), 0]
                word_2 = words_2[start_2 + _popcount(row_2 & _below(iy + sy)), 0]
                out[ix, iy, 0] |= word_1 & ((word_2 >> right) << left)
                both &= both - np.uint64(1)
        return
    for ix in range(x_first, x_last):
        for word in range(rows_1.shape[2]):
            both = rows_1[j, ix, word] & _shifted_word(rows_2[o, ix + sx], word, sy)
            while both:
                iy = 64 * word + np.int64(trailing_zeros(both))
                column_1 = words_1[_position(starts_1[j, ix], rows_1[j, ix], iy)]
                column_2 = words_2[_position(starts_2[o, ix + sx], rows_2[o, ix + sx], iy + sy)]
                for w in range(words_1.shape[1]):
                    out[ix, iy, w] |= column_1[w] & _shifted_word(column_2, w, sz)
                both &= both - np.uint64(1)


@njit(cache=True, nogil=True)
def fuse_one_bin(first, j, second, o, shift, out):
    """Constrained fusion: out (nx1, ny1, W1) |= bin j of map 1 AND bin o of map 2 shifted by
    shift (3,) (maps as BinColumns.arrays)."""
    _fuse_bin(first, j, second, o, shift, out)


@njit(cache=True, nogil=True)
def fuse_all_bins(first, second, second_bins, shifts, occupied, kept, keep):
    """Unconstrained fusion: occupied (nx1, ny1, W1) = OR over the bins j of map 1 of bin j
    AND bin second_bins[j] of map 2 shifted by shifts[j] (3,) (maps as BinColumns.arrays);
    with ``keep``, kept[j] is bin j's AND (kept: (bins, nx1, ny1, W1) zeros; else any array)."""
    for j in range(first[1].shape[0]):
        target = kept[j] if keep else occupied
        _fuse_bin(first, j, second, second_bins[j], shifts[j], target)
        if keep:
            occupied |= kept[j]


@njit(cache=True, nogil=True)
def _count_bits(words):
    total = 0
    for value in words.ravel():
        total += _popcount(value)
    return total


@njit(cache=True, nogil=True)
def _count_bits_in(words, mask):
    """Set bits of dense columns (nx, ny, W) within the z mask (W,) uint64."""
    total = 0
    for i in range(words.shape[0]):
        for j in range(words.shape[1]):
            for k in range(words.shape[2]):
                total += _popcount(words[i, j, k] & mask[k])
    return total


@njit(cache=True, nogil=True)
def fuse_pairs_of_bins(first_pair, last_pair, first, second, first_bins, second_bins, shifts, column_shape, above,
                       counts):
    """Constrained fusion of the pairs p in [first_pair, last_pair) of P (the ranges run on
    threads, see bimanual.threads): counts[p] = (voxels, voxels within the z mask ``above``
    (W1,) uint64) of bin first_bins[p] of map 1 AND bin second_bins[p] of map 2 shifted by
    shifts[p] (3,); column_shape (nx1, ny1, W1), counts (P, 2)."""
    for p in range(first_pair, last_pair):
        occupied = np.zeros(column_shape, dtype=np.uint64)
        _fuse_bin(first, first_bins[p], second, second_bins[p], shifts[p], occupied)
        counts[p, 0] = _count_bits(occupied)
        counts[p, 1] = _count_bits_in(occupied, above)


@njit(cache=True, nogil=True)
def fuse_many_bins(first_of_range, last_of_range, first, second, classes, class_bins, keys, column_shape, above,
                   counts):
    """Unconstrained fusion of the pairs in [first_of_range, last_of_range) of P (the ranges
    run on threads, see bimanual.threads): hand 2's bin class_bins[classes[p], j] and its
    shift keys[p, j] for bin j of hand 1 (kernels.UnconstrainedPlans); counts[p] = (occupied
    voxels of pair p, those within the z mask ``above`` (W1,) uint64), counts (P, 2);
    column_shape (nx1, ny1, W1). Pairs go in blocks of PAIR_BLOCK, bin by bin, so each bin of
    map 1 is read once per block, not once per pair (and map 2's too, when the block's pairs
    share its bins). The columns of more than one word (nz > 64) go here; of one word,
    :func:`bimanual.reachability.dense.fuse_dense_pairs` is faster."""
    x_ranges_1 = first[3]
    shift = np.zeros(3, dtype=np.int64)
    mask = (1 << SHIFT_BITS) - 1
    for first_pair in range(first_of_range, last_of_range, PAIR_BLOCK):
        last_pair = min(last_of_range, first_pair + PAIR_BLOCK)
        occupied = np.zeros((last_pair - first_pair, column_shape[0], column_shape[1], column_shape[2]),
                            dtype=np.uint64)
        for j in range(x_ranges_1.shape[0]):
            if x_ranges_1[j, 0] >= x_ranges_1[j, 1]:
                continue
            for p in range(first_pair, last_pair):
                for axis in range(3):
                    shift[axis] = ((keys[p, j] >> (SHIFT_BITS * (2 - axis))) & mask) - SHIFT_BIAS
                _fuse_bin(first, j, second, class_bins[classes[p], j], shift, occupied[p - first_pair])
        for p in range(first_pair, last_pair):
            counts[p, 0] = _count_bits(occupied[p - first_pair])
            counts[p, 1] = _count_bits_in(occupied[p - first_pair], above)
