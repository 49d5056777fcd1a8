"""The packed-bit layout of a map's cells, owned here and nowhere else.

A map's ``reached`` is (voxels, ceil(bins / 8)) uint8: orientation bin b of voxel v is bit
b & 7 (least significant first) of byte b >> 3 of row v, voxel v = (ix ny + iy) nz + iz of the
grid. Everything that reads or writes cells goes through these helpers (compiled ones for
kernels); :mod:`bimanual.reachability.columns` transposes the same bits per orientation bin.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from bimanual.threads import in_ranges


def bits_shape(voxels: int, bins: int) -> tuple[int, int]:
    """The shape of ``reached`` for a grid of ``voxels`` and ``bins`` orientation bins."""
    return int(voxels), (int(bins) + 7) // 8


def empty_bits(voxels: int, bins: int) -> np.ndarray:
    """A ``reached`` with no cell set."""
    return np.zeros(bits_shape(voxels, bins), dtype=np.uint8)


def unpacked(rows: np.ndarray, bins: int) -> np.ndarray:
    """Rows of ``reached`` (k, ceil(bins / 8)) as booleans (k, bins)."""
    return np.unpackbits(rows, axis=1, count=bins, bitorder="little").astype(bool)


def set_bin(reached: np.ndarray, voxels: np.ndarray, b: int) -> None:
    """Set orientation bin b of the voxels (a mask or indices)."""
    reached[voxels, b >> 3] |= np.uint8(1 << (b & 7))


@njit(cache=True, nogil=True, inline="always")
def has_cell(reached, voxel, b) -> bool:
    """Whether bin b of voxel is set."""
    return (reached[voxel, b >> 3] >> (b & 7)) & 1 == 1


@njit(cache=True, nogil=True, inline="always")
def set_cell(reached, voxel, b) -> bool:
    """Set bin b of voxel; whether it was new."""
    byte, flag = b >> 3, np.uint8(1 << (b & 7))
    if reached[voxel, byte] & flag:
        return False
    reached[voxel, byte] |= flag
    return True


@njit(cache=True, nogil=True, inline="always")
def low_bits(count):
    """The lowest ``count`` bits of a uint64 set (0 <= count <= 64)."""
    return ~np.uint64(0) if count >= 64 else (np.uint64(1) << np.uint64(count)) - np.uint64(1)


@njit(cache=True, nogil=True, inline="always")
def bit_run(reached, voxel, first, count):
    """Bins first .. first + count - 1 of voxel (count <= 64) as the bits of a uint64, bin
    ``first`` the lowest: read a byte at a time (at most 9 bytes)."""
    byte, shift = first >> 3, first & 7
    mask = np.uint64(reached[voxel, byte]) >> np.uint64(shift)
    for i in range(1, ((first + count - 1) >> 3) - byte + 1):
        mask |= np.uint64(reached[voxel, byte + i]) << np.uint64(8 * i - shift)
    return mask & low_bits(count)


@njit(cache=True, nogil=True, inline="always")
def bin_of(byte, bit) -> int:
    """The orientation bin of bit ``bit`` of byte ``byte`` of a row."""
    return byte * 8 + bit


@njit(cache=True, nogil=True)
def _bit_counts(first, last, bits, out):
    for row in range(first, last):
        total = 0
        for byte in range(bits.shape[1]):
            value = bits[row, byte]
            while value:
                value &= value - np.uint8(1)
                total += 1
        out[row] = total


def bit_counts(bits: np.ndarray) -> np.ndarray:
    """Set bits per row (N,) int64 of a packed bit array (N, B) uint8."""
    out = np.zeros(len(bits), dtype=np.int64)
    in_ranges(_bit_counts, len(bits), np.ascontiguousarray(bits, dtype=np.uint8), out, block=4096)
    return out
