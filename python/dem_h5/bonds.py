"""The bond network at a time, replayed from the event log (/events)."""
import numpy as np

FORMED, RUPTURED = 0, 1


def bonds_at(t_events, i, j, kind, t):
    """(M x 2) uint32 array of the pairs (i < j) bonded at time t, sorted by (i, j).

    docs/output.md: the bond network at time t is the set of pairs whose last event at or
    before t is `formed`. "Last" is in time; events at equal times keep the log's order.
    """
    order = np.argsort(t_events, kind="stable")
    order = order[t_events[order] <= t]
    pair_i, pair_j, pair_kind = i[order], j[order], kind[order]
    # One key per pair; the last occurrence of each key is its first one in reverse.
    keys = (pair_i.astype(np.uint64) << np.uint64(32)) | pair_j.astype(np.uint64)
    _, first_in_reverse = np.unique(keys[::-1], return_index=True)
    last = len(keys) - 1 - first_in_reverse
    bonded = last[pair_kind[last] == FORMED]
    edges = np.column_stack([pair_i[bonded], pair_j[bonded]]).astype(np.uint32)
    return edges[np.lexsort((edges[:, 1], edges[:, 0]))] if len(edges) else edges.reshape(0, 2)
