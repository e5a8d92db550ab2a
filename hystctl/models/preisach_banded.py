"""The O(K) step of the discrete Preisach operator (eqs. P1-P3): the input's band only.

:func:`~hystctl.models.preisach.preisach_step` updates every hysteron each sample (O(K^2) for K
bands). Inside band ``p`` every ramp but ``rho_p`` is exactly 0 or 1, so a sample only sets the
rows below ``p`` to 1 and the columns above it to 0, clamps row and column ``p``, and leaves the
block between them alone: :func:`banded_step` touches row and column ``p`` within a band, and
on a band change the rows or columns crossed, with the block's sum updated by the strips that
leave and enter it (summed afresh every :data:`BLOCK_REFRESH` band changes).

Within a band a sample does not sum row and column ``p`` again. The states are non-increasing
along every row and every column (the update ``max(rho_i, min(rho_j, g))`` keeps that, the
ramps being non-increasing in the band), so row ``p`` ends in a run of equal states and column
``p`` starts with one: a rise to ``x`` sets that run and the states just before it that are
``<= x`` to ``x``, and the row's sum is the sum before the run (kept, less the states that
join it) plus ``x`` times the run's weights (a difference of two entries of a table of
:func:`banded_sums`); a fall does the same to the column. So a sample in the band costs the
states it sets, not ``K``. The row and the column are summed afresh when the input enters the
band, where the step also checks that they are non-increasing (a state set from outside may
not be: then every sample sums them, as before); the clamp, both sums and the run are one pass
over the row (:func:`_row_enter`) and one over the column (:func:`_column_enter`). Sums are
taken in four partial sums on unsigned indices (:func:`_wsum`): a fixed order, so the same
numbers on every machine, without a chain of dependent additions or numba's test for negative
indices; with a linear transition (``t = 1``, the twin's) the ramps come from one division,
``y = (u - lo) / h``, as ``clip(y - i, 0, 1)``. Its outputs equal
:func:`~hystctl.models.preisach.preisach_step`'s to the order of summation (2e-13 on a 50-unit
stroke, ``tests/unit/models/test_preisach_banded.py``); the hysteron states are identical. The
piezo twin's two stages use it (:mod:`hystctl.plants.piezo_twin`).
"""

from __future__ import annotations

import numpy as np
from numba import njit, uintp

from hystctl.models.preisach import band_ramp, hysteron_index

__all__ = ["AUX", "BLOCK_REFRESH", "banded_sums", "band_of", "banded_step", "banded_step_at"]


#: length of :func:`banded_step`'s cache
AUX = 12

#: :func:`banded_step` sums its block afresh every this many band changes
BLOCK_REFRESH = 16


def banded_sums(w: np.ndarray, n_levels: int) -> np.ndarray:
    """The tables of :func:`banded_step`, one array of shape (K + 1 + 2 m,).

    ``[0 : K + 1]``: ``cum[p]``, the weights of the rows ``i < p`` summed (``p = 0 .. K``);
    then, per hysteron ``(i, j)`` in :func:`hystctl.models.preisach.hysteron_index` order, the
    weights of its row before it (``w(i, j')``, ``j' < j``: at the diagonal, the whole row
    ``j < i``), then the weights of its column between the diagonal and it (``w(i', j)``,
    ``j < i' < i``; at the diagonal, the whole column ``i' > j``): the weights of a run of
    equal states in row or column ``p`` as a difference of two entries."""
    m = n_levels * (n_levels + 1) // 2
    out = np.zeros(n_levels + 1 + 2 * m)
    row = out[n_levels + 1:n_levels + 1 + m]
    col = out[n_levels + 1 + m:]
    for i in range(n_levels):
        base = hysteron_index(i, 0)
        out[i + 1] = out[i] + float(np.sum(w[base:base + i + 1]))
        row[base:base + i + 1] = np.concatenate([[0.0], np.cumsum(w[base:base + i])])
    for j in range(n_levels):
        acc = 0.0
        for i in range(j + 1, n_levels):
            col[hysteron_index(i, j)] = acc
            acc += float(w[hysteron_index(i, j)])
        col[hysteron_index(j, j)] = acc
    return out


@njit(inline="always", cache=True)
def band_of(u, lo, h, n_levels):
    """Band ``p`` that holds ``u`` (``lo + p h <= u < lo + (p + 1) h``), or -1 outside
    ``[lo, lo + K h)`` (and for NaN); the key of :func:`banded_step`'s cache."""
    if not (u >= lo and u < lo + n_levels * h):
        return -1
    p = int((u - lo) / h)
    if p > n_levels - 1:
        p = n_levels - 1
    return p


@njit(inline="always", cache=True)
def _ramp(y, u, lo, h, t, i):
    """``rho_i(u)`` (eq. P2) given ``y = (u - lo) / h``: ``clip(y - i, 0, 1)`` for a linear
    transition across the band (``t = 1``, no second division), else :func:`band_ramp`."""
    if t == 1.0:
        return min(max(y - i, 0.0), 1.0)
    return band_ramp(u, lo, h, t, i)


@njit(inline="always", cache=True)
def _wsum(g, og, w, start, count):
    """``sum_q w[q] g[og + q]`` over ``q = start .. start + count - 1`` (part of a row), in
    four partial sums on unsigned indices as :func:`_row_raise`."""
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    b = uintp(start)
    o = uintp(og) + b
    m = uintp(count) if count > 0 else uintp(0)
    one, two, three, four = uintp(1), uintp(2), uintp(3), uintp(4)
    j = uintp(0)
    while j + four <= m:
        s0 += w[b + j] * g[o + j]
        s1 += w[b + j + one] * g[o + j + one]
        s2 += w[b + j + two] * g[o + j + two]
        s3 += w[b + j + three] * g[o + j + three]
        j += four
    while j < m:
        s0 += w[b + j] * g[o + j]
        j += one
    return (s0 + s1) + (s2 + s3)


@njit(cache=True)  # a call, not inlined: only on a band change (compile time)
def _strip(g, og, w, i0, i1, j0, count):
    """``sum w g`` over the hysterons ``(i, j)``, ``i0 <= i < i1``, ``j0 <= j < j0 + count``
    (a strip of whole rows' parts), row by row in :func:`_wsum`'s order."""
    acc = 0.0
    if count == 1:
        # one column (a band change by one): _wsum of one term is that term plus zeros, so
        # the same sum, without the partial sums' set-up and a call per row
        if i0 >= i1:
            return acc
        o = uintp(og)
        k = uintp(i0 * (i0 + 1) // 2 + j0)
        i = uintp(i0)
        m = uintp(i1)
        one = uintp(1)
        while i < m:
            acc += w[k] * g[o + k]
            i += one
            k += i
        return acc
    for i in range(i0, i1):
        acc += _wsum(g, og, w, i * (i + 1) // 2 + j0, count)
    return acc


@njit(cache=True)  # a call, not inlined: only on a band change (compile time)
def _row_raise(g, og, w, base, p, x):
    """Row ``p`` (hysterons ``base + j``, ``j < p``) clamped from below by ``x`` in place; its
    weighted sum.

    Four partial sums (``j mod 4``) added pairwise at the end: a fixed order of summation (the
    same numbers on every machine) whose additions do not wait on each other. The indices are
    unsigned (``uintp``): numba then indexes without its test for negative indices."""
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    b = uintp(base)
    o = uintp(og) + b
    m = uintp(p)
    one, two, three, four = uintp(1), uintp(2), uintp(3), uintp(4)
    j = uintp(0)
    while j + four <= m:
        v0 = max(g[o + j], x)
        v1 = max(g[o + j + one], x)
        v2 = max(g[o + j + two], x)
        v3 = max(g[o + j + three], x)
        g[o + j] = v0
        g[o + j + one] = v1
        g[o + j + two] = v2
        g[o + j + three] = v3
        s0 += w[b + j] * v0
        s1 += w[b + j + one] * v1
        s2 += w[b + j + two] * v2
        s3 += w[b + j + three] * v3
        j += four
    while j < m:
        v0 = max(g[o + j], x)
        g[o + j] = v0
        s0 += w[b + j] * v0
        j += one
    return (s0 + s1) + (s2 + s3)


@njit(cache=True)  # a call, not inlined: only on a band change (compile time)
def _column_lower(g, og, w, q, i0, n, x):
    """Column ``p`` (hysterons ``(i, p)``, ``i = i0 = p + 1 .. n - 1``, the first at index
    ``q``, the next ``i + 1`` further) clamped from above by ``x`` in place; its weighted sum,
    in four partial sums and on unsigned indices as :func:`_row_raise`."""
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    o = uintp(og)
    k = uintp(q)
    i = uintp(i0)
    m = uintp(n)
    one, two, three, four = uintp(1), uintp(2), uintp(3), uintp(4)
    while i + four <= m:
        k1 = k + i + one
        k2 = k1 + i + two
        k3 = k2 + i + three
        v0 = min(g[o + k], x)
        v1 = min(g[o + k1], x)
        v2 = min(g[o + k2], x)
        v3 = min(g[o + k3], x)
        g[o + k] = v0
        g[o + k1] = v1
        g[o + k2] = v2
        g[o + k3] = v3
        s0 += w[k] * v0
        s1 += w[k1] * v1
        s2 += w[k2] * v2
        s3 += w[k3] * v3
        k = k3 + i + four
        i += four
    while i < m:
        v0 = min(g[o + k], x)
        g[o + k] = v0
        s0 += w[k] * v0
        k += i + one
        i += one
    return (s0 + s1) + (s2 + s3)


@njit(cache=True)  # a call, not inlined: only on a band change (compile time)
def _row_enter(g, og, w, base, p, x):
    """Row ``p`` on entering its band: clamped from below by ``x`` in place, and its cache
    entries, in one pass.

    Returns ``(R, L_r, j_r, F_r)``: the row's weighted sum (four partial sums, as
    :func:`_row_raise`), the level of the run of states equal to its last one, where that run
    starts and the weighted sum before it (one sum in ``j`` order); ``(R, 0, -1, 0)`` when
    the row is not non-increasing (a state set from outside: no shortcut in this band). The
    run's start and sum are taken where a state differs from the one before, by selects, not
    branches (the states' pattern is data, a branch on it is mispredicted)."""
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    if p == 0:
        return 0.0, 0.0, 0, 0.0
    b = uintp(base)
    o = uintp(og) + b
    m = uintp(p)
    one, two, three, four = uintp(1), uintp(2), uintp(3), uintp(4)
    # the run: its start (the last j whose state differs from the one before) and the sum
    # before it; whether a state exceeds the one before (not non-increasing)
    seq = 0.0
    fr = 0.0
    jr = uintp(0)
    rising = False
    last = max(g[o], x)
    j = uintp(0)
    while j + four <= m:
        v0 = max(g[o + j], x)
        v1 = max(g[o + j + one], x)
        v2 = max(g[o + j + two], x)
        v3 = max(g[o + j + three], x)
        g[o + j] = v0
        g[o + j + one] = v1
        g[o + j + two] = v2
        g[o + j + three] = v3
        t0 = w[b + j] * v0
        t1 = w[b + j + one] * v1
        t2 = w[b + j + two] * v2
        t3 = w[b + j + three] * v3
        s0 += t0
        s1 += t1
        s2 += t2
        s3 += t3
        ch = v0 != last
        rising = rising | (last < v0)
        jr = (j) if ch else jr
        fr = seq if ch else fr
        seq += t0
        ch = v1 != v0
        rising = rising | (v0 < v1)
        jr = (j + one) if ch else jr
        fr = seq if ch else fr
        seq += t1
        ch = v2 != v1
        rising = rising | (v1 < v2)
        jr = (j + two) if ch else jr
        fr = seq if ch else fr
        seq += t2
        ch = v3 != v2
        rising = rising | (v2 < v3)
        jr = (j + three) if ch else jr
        fr = seq if ch else fr
        seq += t3
        last = v3
        j += four
    while j < m:
        v0 = max(g[o + j], x)
        g[o + j] = v0
        t0 = w[b + j] * v0
        s0 += t0
        ch = v0 != last
        rising = rising | (last < v0)
        jr = j if ch else jr
        fr = seq if ch else fr
        seq += t0
        last = v0
        j += one
    total = (s0 + s1) + (s2 + s3)
    if rising:
        return total, 0.0, -1, 0.0
    return total, last, int(jr), fr


@njit(cache=True)  # a call, not inlined: only on a band change (compile time)
def _column_enter(g, og, w, q, i0, n, x):
    """Column ``p`` (first hysteron at ``q``, rows ``i0 = p + 1 .. n - 1``) on entering its
    band: clamped from above by ``x`` in place, and its cache entries, in one pass.

    Returns ``(C, L_c, c, F_c)``: the column's weighted sum (four partial sums, as
    :func:`_column_lower`), the level and the length of the run of states equal to its
    first one and the weighted sum of the rest (one sum in ``i`` order); ``(C, 0, -1, 0)``
    when the column is not non-increasing. Selects, not branches, as :func:`_row_enter`."""
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    if i0 >= n:
        return 0.0, 0.0, 0, 0.0
    o = uintp(og)
    k = uintp(q)
    i = uintp(i0)
    m = uintp(n)
    one, two, three, four = uintp(1), uintp(2), uintp(3), uintp(4)
    first = min(g[o + k], x)
    prev = first
    c = 0
    run = True
    fc = 0.0
    rising = False
    while i + four <= m:
        k1 = k + i + one
        k2 = k1 + i + two
        k3 = k2 + i + three
        v0 = min(g[o + k], x)
        v1 = min(g[o + k1], x)
        v2 = min(g[o + k2], x)
        v3 = min(g[o + k3], x)
        g[o + k] = v0
        g[o + k1] = v1
        g[o + k2] = v2
        g[o + k3] = v3
        t0 = w[k] * v0
        t1 = w[k1] * v1
        t2 = w[k2] * v2
        t3 = w[k3] * v3
        s0 += t0
        s1 += t1
        s2 += t2
        s3 += t3
        rising = rising | (prev < v0) | (v0 < v1) | (v1 < v2) | (v2 < v3)
        run = run & (v0 == first)
        c += 1 if run else 0
        fc += 0.0 if run else t0
        run = run & (v1 == first)
        c += 1 if run else 0
        fc += 0.0 if run else t1
        run = run & (v2 == first)
        c += 1 if run else 0
        fc += 0.0 if run else t2
        run = run & (v3 == first)
        c += 1 if run else 0
        fc += 0.0 if run else t3
        prev = v3
        k = k3 + i + four
        i += four
    while i < m:
        v0 = min(g[o + k], x)
        g[o + k] = v0
        t0 = w[k] * v0
        s0 += t0
        rising = rising | (prev < v0)
        run = run & (v0 == first)
        c += 1 if run else 0
        fc += 0.0 if run else t0
        prev = v0
        k += i + one
        i += one
    total = (s0 + s1) + (s2 + s3)
    if rising:
        return total, 0.0, -1, 0.0
    return total, first, c, fc


@njit(inline="always", cache=True)
def banded_step_at(u, lo, h, t, w, b, g, og, aux, oa, cum, n):
    """:func:`banded_step` on ``g[og:og + m]`` and ``aux[oa:oa + AUX]``: offsets, not slices
    (no view made a sample); ``g`` and ``aux`` may be the same array."""
    # band_of, with (u - lo) / h kept: the ramps of a linear transition (t = 1) are
    # clip(y - i, 0, 1), eq. P2 as the plain-Python step evaluates it, one division a sample
    y = (u - lo) / h
    if not (u >= lo and u < lo + n * h):
        p = -1
    else:
        p = int(y)
        if p > n - 1:
            p = n - 1
    prev = int(aux[oa])
    if p < 0:
        aux[oa] = -1.0
        for q in range(1, AUX):
            aux[oa + q] = 0.0
        m = w.shape[0]
        if u >= lo + n * h:  # every ramp is 1
            for q in range(m):
                g[og + q] = 1.0
            return b + cum[n]
        if u < lo:  # every ramp is 0
            for q in range(m):
                g[og + q] = 0.0
            return b
        # NaN: the clamps of (P3) do nothing
        acc = b
        for q in range(m):
            acc += w[q] * g[og + q]
        return acc
    x = _ramp(y, u, lo, h, t, p)
    if prev != p:
        # the block's sum: from the last one, less the strip that leaves it and plus the
        # strip that enters it (both summed before the rows and columns are set), or afresh
        # (without a last band, and every BLOCK_REFRESH band changes: bounded rounding)
        cnt = aux[oa + 5]
        fresh = prev < 0 or cnt >= BLOCK_REFRESH - 1
        if not fresh:
            if p > prev:
                leave = _strip(g, og, w, prev + 1, p + 1, 0, prev)  # rows prev + 1 .. p, j < prev
                enter = _strip(g, og, w, p + 1, n, prev, p - prev)  # j = prev .. p - 1, rows > p
            else:
                leave = _strip(g, og, w, prev + 1, n, p, prev - p)  # j = p .. prev - 1, i > prev
                enter = _strip(g, og, w, p + 1, prev + 1, 0, p)  # rows p + 1 .. prev, j < p
            block = (aux[oa + 1] - leave) + enter
        # the rows from the last band's neighbour below up to p - 1 to 1, the columns from
        # p + 1 up to the last band's neighbour above to 0 (all of them without a last band);
        # the neighbours p - 1 and p + 1 by their ramps, which rounding can leave a hair
        # short of 1 (0) for an input on a band's edge
        if prev < 0:
            lo_row = 0
            hi_col = n - 1
        else:
            lo_row = prev - 1 if prev > 0 else 0
            hi_col = prev + 1 if prev < n - 1 else n - 1
        for i in range(lo_row, p - 1):
            base = i * (i + 1) // 2
            for j in range(i + 1):
                g[og + base + j] = 1.0
        # with a linear transition (t = 1) the neighbours' ramps are exactly 1 and 0, and after
        # a sample in band prev the rows below prev - 1 are exactly 1, the columns above
        # prev + 1 exactly 0 (set so on entering a band, never touched within it): a move up
        # by one band leaves column p + 1 (= prev + 2) as its clamp would, a move down row
        # p - 1 (= prev - 2)
        linear = t == 1.0 and prev >= 0
        if p >= 1 and not (linear and p == prev - 1):
            r = _ramp(y, u, lo, h, t, p - 1)
            base = (p - 1) * p // 2
            for j in range(p - 1):
                if g[og + base + j] < r:
                    g[og + base + j] = r
            g[og + base + p - 1] = r
        if p + 1 <= n - 1 and not (linear and p == prev + 1):
            r = _ramp(y, u, lo, h, t, p + 1)
            q = (p + 1) * (p + 2) // 2 + p + 1  # hysteron (p + 1, p + 1)
            g[og + q] = r
            for i in range(p + 2, n):
                q += i
                if g[og + q] > r:
                    g[og + q] = r
        for i in range(p + 2, n if hi_col >= p + 2 else 0):
            base = i * (i + 1) // 2
            top = i if i < hi_col else hi_col
            for j in range(p + 2, top + 1):
                g[og + base + j] = 0.0
        if fresh:
            block = _strip(g, og, w, p + 1, n, 0, p)
            aux[oa + 5] = 0.0
        else:
            aux[oa + 5] = cnt + 1.0
        aux[oa] = float(p)
        aux[oa + 1] = block
        aux[oa + 2] = np.nan  # row and column p both afresh
    base = p * (p + 1) // 2
    xp = aux[oa + 2]
    m = w.shape[0]
    rows = n + 1  # the tables of banded_sums after cum
    cols = n + 1 + m
    # after the last sample (at xp, same band) row p is >= xp and column p <= xp: a rise
    # leaves the column as it is, a fall the row
    if not xp == xp:
        s, lr, jr, fr = _row_enter(g, og, w, base, p, x)
        aux[oa + 3] = s
        aux[oa + 6] = lr
        aux[oa + 7] = float(jr)
        aux[oa + 8] = fr
        s, lc, c, fc = _column_enter(g, og, w, base + p + p + 1, p + 1, n, x)
        aux[oa + 4] = s
        aux[oa + 9] = lc
        aux[oa + 10] = float(c)
        aux[oa + 11] = fc
    elif x > xp:
        jr = int(aux[oa + 7])
        if jr < 0:
            aux[oa + 3] = _row_raise(g, og, w, base, p, x)
        elif x > aux[oa + 6]:
            # row p is non-increasing: its states below x are the run at its end (j >= jr,
            # at level L_r) and the states just before it that x reaches
            fr = aux[oa + 8]
            o = uintp(og + base)
            while jr > 0 and g[o + uintp(jr - 1)] <= x:
                jr -= 1
                fr -= w[uintp(base + jr)] * g[o + uintp(jr)]
            for j in range(jr, p):
                g[o + uintp(j)] = x
            aux[oa + 6] = x
            aux[oa + 7] = float(jr)
            aux[oa + 8] = fr
            aux[oa + 3] = fr + x * (cum[uintp(rows + base + p)] - cum[uintp(rows + base + jr)])
    elif x < xp:
        c = int(aux[oa + 10])
        q0 = base + p + p + 1  # hysteron (p + 1, p)
        if c < 0:
            aux[oa + 4] = _column_lower(g, og, w, q0, p + 1, n, x)
        elif x < aux[oa + 9]:
            # column p is non-increasing: its states above x are the run at its top (c of
            # them, at level L_c) and the states just after it that x reaches
            fc = aux[oa + 11]
            o = uintp(og)
            i = p + 1
            k = q0
            for _ in range(c):
                g[o + uintp(k)] = x
                k += i + 1
                i += 1
            while i < n and g[o + uintp(k)] >= x:
                fc -= w[uintp(k)] * g[o + uintp(k)]
                g[o + uintp(k)] = x
                c += 1
                k += i + 1
                i += 1
            # the weights of the run: the column's before row i (or the whole column)
            run = cum[uintp(cols + k)] if i < n else cum[uintp(cols + base + p)]
            aux[oa + 9] = x
            aux[oa + 10] = float(c)
            aux[oa + 11] = fc
            aux[oa + 4] = fc + x * run
    g[og + base + p] = x
    aux[oa + 2] = x
    return b + cum[p] + aux[oa + 1] + aux[oa + 3] + w[base + p] * x + aux[oa + 4]


@njit(inline="always", cache=True)
def banded_step(u, lo, h, t, w, b, g, aux, cum, n):
    """One sample of eqs. P2, P3, P1, the same as :func:`preisach_step`, in O(K) a sample at
    most (a sample inside the last one's band: the states it sets).

    Inside band ``p`` every ramp but ``rho_p`` is 0 or 1 (``rho_i = 1`` for ``i < p``, 0 for
    ``i > p``, also for a transition below 1), so (P3) sets the rows ``i < p`` to 1 and the
    columns ``j > p`` to 0, clamps row ``p`` from below and column ``p`` from above by
    ``x = rho_p(u)``, and leaves the block ``i > p, j < p`` as it was. After a sample in band
    ``p`` the rows below it are 1 and the columns above it 0: another sample in the same band
    touches row and column ``p`` alone (``K`` hysterons; a rise only the row, a fall only the
    column), and the output is ``b + cum[p] + S + (row and column p)`` with ``S`` the block's
    weighted sum, kept with ``p`` in ``aux``. A sample in another band sets only the rows
    (columns) between the two bands and updates ``S`` by the strips that leave and enter the
    block (O(K) per band crossed), summing it afresh every :data:`BLOCK_REFRESH` band changes
    (the rounding carried over is that of at most 16 updates). Inside the band the row's
    (column's) sum is the sum outside its run of equal states plus ``x`` times the run's
    weights, the run grown by the states ``x`` reaches (module docstring): O(states set), the
    rounding carried over that of one band visit.

    The states are those of :func:`preisach_step` (the neighbouring bands' rows by their
    ramps, which rounding leaves a hair below 1 on a band's edge); the output differs by the
    order of the sum (measured: <= 2e-13 on a stroke of 50,
    ``tests/unit/models/test_preisach_banded.py``).

    Parameters
    ----------
    u, lo, h, t, w, b, g
        As :func:`preisach_step` (``g`` advanced in place).
    aux : ndarray, shape (AUX,) = (12,)
        ``[p, S, x, R, C, c, L_r, j_r, F_r, L_c, n_c, F_c]``: the band of the last sample (-1:
        unknown, e.g. a state set from outside, or the input was outside the grid), its
        block's sum, its ramp ``x``, the weighted sums of row ``p`` (``j < p``) and column
        ``p`` (``i > p``), the band changes since the block was last summed afresh; the level
        of the run of equal states at the row's end, where it starts, the weighted sum before
        it; the level of the run at the column's top, its length, the weighted sum after it
        (``j_r`` or ``n_c`` -1, levels and sums 0: that row or column was not non-increasing
        when the band was entered); updated in place. A rise within the band clamps the row
        alone (the column is ``<= x`` already), a fall the column alone.
    cum : ndarray, shape (K + 1 + 2 m,)
        :func:`banded_sums` of ``w``.
    n : int
        ``K``.

    Returns
    -------
    y : float
        Output, equal to :func:`preisach_step`'s to rounding (the sum's order differs).
    """
    return banded_step_at(u, lo, h, t, w, b, g, 0, aux, 0, cum, n)
