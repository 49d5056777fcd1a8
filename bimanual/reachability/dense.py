"""Every orientation bin's voxel columns dense and padded, for the unconstrained fusion of many
grasp pairs in vector instructions.

Unconstrained fusion (Sundaram et al. Alg. 4) ANDs, for each of the 10,000 orientation bins of
hand 1, map 1's columns with map 2's shifted by the pair's whole-voxel shift, and ORs the
results: per pair, about 300,000 runs of columns along y. :mod:`bimanual.reachability.columns`
keeps only the filled columns, which makes a shifted column a count of bits away; here, for
maps whose columns are one word (nz <= 64), every column of a bin is kept, row by row, so that
a run of columns along y is a run of consecutive words, ANDed four at a time
(:func:`_or_and_shifted`, one vector operation). Each row is padded with ``PAD`` zero words
on either side and its length rounded up to four, so that a run may start and end on a
multiple of four: the extra words it reads are either zero or the true columns there, and the
extra words it writes receive the true AND there. The voxels found are the same as the compact
kernels', bit for bit (tests/test_reachability.py compares both, and the per-voxel algorithm).

Size: bins x nx x (ny rounded up to 4, + 2 PAD) words: 154 MB for a Panda's default map
(10,000 bins, 40 x 40 voxels), made in memory when an unconstrained fusion of many pairs asks
for it, and shared by a twin arm whose columns are the same.
"""

from __future__ import annotations

from dataclasses import dataclass

import llvmlite.ir as ir
import numpy as np
from numba import njit, types
from numba.cpython.unsafe.numbers import trailing_zeros
from numba.extending import intrinsic

from bimanual.reachability.columns import _popcount
from bimanual.reachability.kernels import SHIFT_BIAS, SHIFT_BITS
from bimanual.threads import in_ranges

LANES = 4              # words of one vector operation (256 bits)
PAD = LANES            # zero words on either side of a row
PAIR_BLOCK = 32        # pairs fused together bin by bin (each bin read once for them)


@intrinsic
def _or_and_shifted(typingctx, out, first, second, out_at, first_at, second_at, right, left):
    """out[out_at + k] |= first[first_at + k] & ((second[second_at + k] >> right) << left) for
    k < LANES, as one vector operation (arrays 1-d uint64, C-contiguous; right, left < 64)."""
    signature = types.void(out, first, second, types.intp, types.intp, types.intp, types.uint64, types.uint64)

    def codegen(context, builder, signature, arguments):
        vector = ir.VectorType(ir.IntType(64), LANES)
        out_value, first_value, second_value, out_index, first_index, second_index, right_value, left_value = arguments

        def pointer(value, array_type, index):
            array = context.make_array(array_type)(context, builder, value)
            return builder.bitcast(builder.gep(array.data, [index]), vector.as_pointer())

        def splat(value):
            lane = builder.insert_element(ir.Constant(vector, ir.Undefined), value, ir.Constant(ir.IntType(32), 0))
            return builder.shuffle_vector(lane, ir.Constant(vector, ir.Undefined),
                                          ir.Constant(ir.VectorType(ir.IntType(32), LANES), [0] * LANES))

        to_out = pointer(out_value, signature.args[0], out_index)
        to_first = pointer(first_value, signature.args[1], first_index)
        to_second = pointer(second_value, signature.args[2], second_index)
        shifted = builder.shl(builder.lshr(builder.load(to_second, align=8), splat(right_value)), splat(left_value))
        fused = builder.or_(builder.load(to_out, align=8), builder.and_(builder.load(to_first, align=8), shifted))
        builder.store(fused, to_out, align=8)
        return context.get_dummy_value()

    return signature, codegen


@dataclass(frozen=True)
class DenseBins:
    """Attributes:
        words: (bins nx width,) uint64, column (j, ix, iy) at (j nx + ix) width + PAD + iy.
        boxes: (bins, 4) int64, each bin's filled columns within [x0, x1) x [y0, y1) (x0 >= x1: none).
        z_levels: (bins,) uint64, the OR of a bin's columns.
        nx, ny, width: voxels along x and y; words per padded row.
    """

    words: np.ndarray
    boxes: np.ndarray
    z_levels: np.ndarray
    nx: int
    ny: int
    width: int

    @classmethod
    def of(cls, columns) -> "DenseBins | None":
        """The dense bins of a map's compact columns (BinColumns); None for columns of more
        than one word (nz > 64), which the compact kernels fuse."""
        nx, ny, _ = columns.shape
        if columns.words.shape[1] != 1:
            return None
        width = -(-ny // LANES) * LANES + 2 * PAD
        words = np.zeros(columns.bins * nx * width, dtype=np.uint64)
        boxes = np.zeros((columns.bins, 4), dtype=np.int64)
        in_ranges(_fill, columns.bins, columns.words, columns.starts, columns.rows, width, words, boxes)
        return cls(words, boxes, np.ascontiguousarray(columns.z_levels[:, 0]), int(nx), int(ny), int(width))

    @property
    def arrays(self) -> tuple:
        """(words, boxes, z_levels, nx, width): the form the fusion kernel takes."""
        return self.words, self.boxes, self.z_levels, self.nx, self.width


@njit(cache=True, nogil=True)
def _fill(first, last, words, starts, rows, width, dense, boxes):
    """The dense rows and boxes of bins [first, last) from compact columns (one word each)."""
    nx = starts.shape[1]
    for b in range(first, last):
        x0, x1, y0, y1 = nx, 0, width, 0
        for ix in range(nx):
            k = starts[b, ix]
            row = (b * nx + ix) * width + PAD
            for w in range(rows.shape[2]):
                bits = rows[b, ix, w]
                while bits:
                    iy = 64 * w + np.int64(trailing_zeros(bits))
                    dense[row + iy] = words[k, 0]
                    x0, x1, y0, y1 = min(x0, ix), ix + 1, min(y0, iy), max(y1, iy + 1)
                    k += 1
                    bits &= bits - np.uint64(1)
        boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3] = x0, x1, y0, y1


@njit(cache=True, nogil=True)
def fuse_dense_pairs(first_of_range, last_of_range, first, second, classes, class_bins, keys, above, counts):
    """Unconstrained fusion of the pairs p in [first_of_range, last_of_range) of P (the ranges
    run on threads): counts[p] = (voxels, voxels within the z mask ``above``) of the OR over
    bins j of map 1's bin j AND map 2's bin class_bins[classes[p], j] shifted by keys[p, j]
    (kernels.UnconstrainedPlans); maps as DenseBins.arrays, ``above`` (1,) uint64. Pairs go in blocks of PAIR_BLOCK, bin by bin (pairs of one class side by side read
    map 2's bin once)."""
    words_1, boxes_1, z_1, nx, width_1 = first
    words_2, boxes_2, z_2, nx_2, width_2 = second
    mask = (1 << SHIFT_BITS) - 1
    out_width = width_1 - 2 * PAD
    for first_pair in range(first_of_range, last_of_range, PAIR_BLOCK):
        last_pair = min(last_of_range, first_pair + PAIR_BLOCK)
        occupied = np.zeros((last_pair - first_pair) * nx * out_width, dtype=np.uint64)
        for j in range(boxes_1.shape[0]):
            x0, x1, y0, y1 = boxes_1[j, 0], boxes_1[j, 1], boxes_1[j, 2], boxes_1[j, 3]
            if x0 >= x1:
                continue
            for p in range(first_pair, last_pair):
                o = class_bins[classes[p], j]
                key = keys[p, j]
                sx = ((key >> (2 * SHIFT_BITS)) & mask) - SHIFT_BIAS
                sy = ((key >> SHIFT_BITS) & mask) - SHIFT_BIAS
                sz = (key & mask) - SHIFT_BIAS
                if sz >= 64 or sz <= -64:
                    continue                           # one word a column: no level in common
                right, left = np.uint64(max(sz, 0)), np.uint64(max(-sz, 0))
                if (z_1[j] & ((z_2[o] >> right) << left)) == 0:
                    continue
                xa, xb = max(x0, boxes_2[o, 0] - sx), min(x1, boxes_2[o, 1] - sx)
                ya, yb = max(y0, boxes_2[o, 2] - sy), min(y1, boxes_2[o, 3] - sy)
                if xa >= xb or ya >= yb:
                    continue
                start = ya - ya % LANES
                runs = (yb - start + LANES - 1) // LANES
                out_row = (p - first_pair) * nx * out_width + start
                for ix in range(xa, xb):
                    at_out = out_row + ix * out_width
                    at_1 = (j * nx + ix) * width_1 + PAD + start
                    at_2 = (o * nx_2 + ix + sx) * width_2 + PAD + start + sy
                    for r in range(runs):
                        _or_and_shifted(occupied, words_1, words_2, at_out + LANES * r, at_1 + LANES * r,
                                        at_2 + LANES * r, right, left)
        for p in range(first_pair, last_pair):
            total, within = 0, 0
            base = (p - first_pair) * nx * out_width
            for k in range(base, base + nx * out_width):
                total += _popcount(occupied[k])
                within += _popcount(occupied[k] & above[0])
            counts[p, 0], counts[p, 1] = total, within
