"""Slot bookkeeping after an edit changed the fields: order, trapped base, duplicate cells.

The slot layout is ``core.fields.state``'s: per vertex K (cell, value) slots, largest first
(ties: smaller cell id first), empty slots (id -1) last. Every function works in place.
"""

from __future__ import annotations

import numpy as np

from ..fields import FieldState


def compact_slots(st: FieldState) -> None:
    """Move empty slots to the end and keep slots sorted by value (ties: smaller id). In place."""
    key_val = np.where(st.ids >= 0, st.vals, -1.0)
    key_id = np.where(st.ids >= 0, st.ids, np.iinfo(np.int32).max)
    order = row_order(key_val, key_id)
    st.ids[:] = np.take_along_axis(st.ids, order, axis=1)
    st.vals[:] = np.take_along_axis(st.vals, order, axis=1)


def row_order(val: np.ndarray, cid: np.ndarray) -> np.ndarray:
    """Per-row order by value descending, then id ascending. (n, K) int."""
    n, K = val.shape
    rows = np.repeat(np.arange(n), K)
    o = np.lexsort((cid.ravel(), -val.ravel(), rows))
    return (o - rows * K).reshape(n, K)


def absorb_trapped_base(st: FieldState, rows: np.ndarray, frozen: np.ndarray) -> None:
    """Give base left at ``rows`` (bool mask) to the largest unfrozen cell there. In place."""
    free = (st.ids >= 0) & ~frozen[np.maximum(st.ids, 0)]
    has = rows & (st.base > 0) & free.any(axis=1)
    if not has.any():
        return
    idx = np.flatnonzero(has)
    best = np.argmax(np.where(free[idx], st.vals[idx], -1.0), axis=1)
    st.vals[idx, best] += st.base[idx]
    st.base[idx] = 0.0
    sub = FieldState(st.ids[idx], st.vals[idx], st.base[idx])
    compact_slots(sub)
    st.ids[idx], st.vals[idx] = sub.ids, sub.vals


def merge_duplicate_slots(st: FieldState) -> None:
    """Sum slots that now carry the same cell id (after a merge), then compact. In place."""
    n, K = st.ids.shape
    for a in range(K):
        for b in range(a + 1, K):
            dup = (st.ids[:, a] == st.ids[:, b]) & (st.ids[:, a] >= 0)
            st.vals[dup, a] += st.vals[dup, b]
            st.vals[dup, b] = 0.0
            st.ids[dup, b] = -1
    compact_slots(st)
