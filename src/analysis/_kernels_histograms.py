"""Numba kernels of the accumulator: histograms with an O(1) bin lookup.

The bin of a value is the one ``numpy.searchsorted(edges, x, side="right")`` gives
(0 below the first edge, nb + 1 at or above the last), exactly, for every layout
(tested against searchsorted at the edges and their neighbouring floats):

* ``BINS_TABLE`` (edges[1] > 0, e.g. log-spaced edges): above edges[1] the bit pattern
  of a positive float grows with its value, so its top bits index cells of equal width
  in log2 x, each holding at most one edge: bin = table_bin[cell] + (x >= split[cell]);
* ``BINS_LINEAR`` (equal widths): a guess from (x - a) b, corrected against the edges;
* ``BINS_GENERAL``: bisection.

Counts are integers, so their order does not matter: :func:`histogram_add` spreads
consecutive increments over ``HIST_COPIES`` copies of the histogram (consecutive values
often fall in one bin, a store-to-load dependence the CPU predicts badly), which the
caller adds up at the end.
"""

from __future__ import annotations

import numba
import numpy as np

from toolchain import jit

HIST_COPIES = 8   # copies of a histogram that consecutive increments rotate over

# Histogram edge layouts (layout[L_KIND], see bins_layout).
BINS_GENERAL = 0
BINS_LINEAR = 1
BINS_TABLE = 2

# Slots of the float64 array ``layout``.
L_KIND = 0     # BINS_*
L_ORIGIN = 1   # BINS_LINEAR: the first edge a
L_SCALE = 2    # BINS_LINEAR: bins per unit length b
L_SHIFT = 3    # BINS_TABLE: right shift of the bit pattern
L_K0 = 4       # BINS_TABLE: the shifted bit pattern of the first cell
N_LAYOUT = 5


def bins_layout(edges):
    """Lookup structure of a set of histogram edges: (layout, table_bin, table_split).

    layout = [kind, a, b, shift, k0] (float64; slots L_KIND, L_ORIGIN, L_SCALE, L_SHIFT, L_K0).
    BINS_TABLE (edges[1] > 0): values below edges[1] are in the first bin; above it,
    the bit pattern of a positive float is monotonic in its value, so
    ``(bits(x) >> shift) - k0`` indexes cells of equal width in log2 x.  shift is
    chosen so that no cell holds more than one edge strictly inside it, and then
    bin(x) = table_bin[cell] + (x >= table_split[cell]), exactly, without branches.
    BINS_LINEAR (equal widths): guess (x - a) * b, corrected against the edges.
    BINS_GENERAL: bisection.
    """
    e = np.asarray(edges, dtype=np.float64)
    n = e.size - 1
    none = (np.zeros(0, np.int64), np.zeros(0, np.float64))
    if e.size > 1 and e[1] > 0:
        bits = e[1:].view(np.int64)
        for mant_bits in range(3, 17):
            shift = 52 - mant_bits
            k = bits >> shift
            k0, k1 = int(k[0]), int(k[-1])
            if k1 - k0 + 1 > 1 << 17:
                break
            inner = bits[(bits & ((1 << shift) - 1)) != 0]
            if inner.size and np.bincount((inner >> shift) - k0).max() > 1:
                continue
            cells = np.arange(k0, k1 + 1, dtype=np.int64)
            lower = (cells << shift).view(np.float64)
            table_bin = np.searchsorted(e, lower, side="right").astype(np.int64)
            table_split = np.full(cells.size, np.inf)
            table_split[(inner >> shift) - k0] = inner.view(np.float64)
            return _layout(BINS_TABLE, shift=shift, k0=k0), table_bin, table_split
    d = np.diff(e)
    if np.allclose(d, d[0], rtol=1e-9, atol=0.0):
        return _layout(BINS_LINEAR, origin=e[0], scale=n / (e[-1] - e[0])), *none
    return _layout(BINS_GENERAL), *none


def _layout(kind, origin=0.0, scale=0.0, shift=0, k0=0):
    layout = np.zeros(N_LAYOUT)
    layout[L_KIND], layout[L_ORIGIN], layout[L_SCALE] = kind, origin, scale
    layout[L_SHIFT], layout[L_K0] = shift, k0
    return layout


@numba.njit(inline="always")
def _table_cell(x, shift, k0, top):
    """The BINS_TABLE cell of x, clamped to 0..top (the table's last cell): integer
    operations only.  A value below edges[1] or at/above edges[-1] gets a clamped cell
    that _table_bin overrides."""
    return min(max((np.float64(x).view(np.int64) >> shift) - k0, np.int64(0)), top)


@numba.njit(inline="always")
def _table_cells(values, nv, shift, k0, top, cells):
    """cells[k] = _table_cell(values[k]) for k < nv, in a loop that vectorises."""
    for k in range(np.uint64(0), np.uint64(nv)):
        cells[k] = _table_cell(values[k], shift, k0, top)


@numba.njit(inline="always")
def _table_bin(x, cell, e0, e1, elast, ne, table_bin, table_split):
    """Histogram slot of x from its cell (_table_cells) for the BINS_TABLE layout (edges[0],
    edges[1], edges[-1] hoisted by the caller).  Inlined into the loops that use it (an
    out-of-line call would pass the tables with their reference counts for every value)."""
    c = np.uint64(cell)
    b = table_bin[c] + np.int64(x >= table_split[c])
    if x < e1:
        b = 1 if x >= e0 else 0
    elif x >= elast:
        b = ne
    return b


@jit()
def _bin_index(edges, layout, table_bin, table_split, x):
    """Histogram slot: 0 below edges[0], i+1 for edges[i] <= x < edges[i+1], nb+1 at/above the top.

    The same answer as numpy.searchsorted(edges, x, side="right"), see bins_layout.
    """
    ne = edges.shape[0]
    kind = layout[L_KIND]
    if kind == BINS_TABLE:
        c = _table_cell(x, np.int64(layout[L_SHIFT]), np.int64(layout[L_K0]),
                        np.int64(table_bin.shape[0] - 1))
        return _table_bin(x, c, edges[0], edges[1], edges[ne - 1], ne, table_bin, table_split)
    if x < edges[0]:
        b = 0
    elif x >= edges[ne - 1]:
        b = ne
    elif kind == BINS_GENERAL:
        lo = 0
        n = ne
        while n > 1:
            half = n >> 1
            lo += half * (edges[lo + half] <= x)
            n -= half
        b = lo + 1
    else:
        i = int((x - layout[L_ORIGIN]) * layout[L_SCALE])
        i = min(max(i, 0), ne - 2)
        while edges[i] > x:
            i -= 1
        while edges[i + 1] <= x:
            i += 1
        b = i + 1
    return b


@jit()
def bin_indices(edges, layout, table_bin, table_split, x):
    """The histogram slots of an array of values, by the lookup histogram_add uses
    (tests compare it with numpy.searchsorted)."""
    n = x.shape[0]
    out = np.empty(n, np.int64)
    ne = edges.shape[0]
    if layout[L_KIND] == BINS_TABLE:
        e0, e1, elast = edges[0], edges[1], edges[ne - 1]
        _table_cells(x, n, np.int64(layout[L_SHIFT]), np.int64(layout[L_K0]),
                     np.int64(table_bin.shape[0] - 1), out)
        for k in range(n):
            out[k] = _table_bin(x[k], out[k], e0, e1, elast, ne, table_bin, table_split)
    else:
        for k in range(n):
            out[k] = _bin_index(edges, layout, table_bin, table_split, x[k])
    return out


@jit(error_model="numpy")
def histogram_add(values, nv, edges, layout, table_bin, table_split, hist, hc, cells):
    """Add values[:nv] to the histogram copies hist[HIST_COPIES, nb + 2] (the lookup of
    _bin_index); returns the next copy to use.  For the table layout the cells of all
    values come first, in a vectorised loop (``cells``, >= nv int64, is its work space),
    and the increments use unsigned indices into the flattened copies (no wrap-around
    code per increment)."""
    ne = edges.shape[0]
    nbin = np.uint64(hist.shape[1])
    flat = hist.reshape(hist.shape[0] * hist.shape[1])
    if layout[L_KIND] == BINS_TABLE:
        e0, e1, elast = edges[0], edges[1], edges[ne - 1]
        _table_cells(values, nv, np.int64(layout[L_SHIFT]), np.int64(layout[L_K0]),
                     np.int64(table_bin.shape[0] - 1), cells)
        for k in range(np.uint64(0), np.uint64(nv)):
            b = _table_bin(values[k], cells[k], e0, e1, elast, ne, table_bin, table_split)
            flat[np.uint64(hc) * nbin + np.uint64(b)] += 1
            hc = (hc + 1) & (HIST_COPIES - 1)
    else:
        for k in range(nv):
            hist[hc, _bin_index(edges, layout, table_bin, table_split, values[k])] += 1
            hc = (hc + 1) & (HIST_COPIES - 1)
    return hc

