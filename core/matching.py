"""Matching an output stroke's neighbourhood against the exemplar's.

Each output neighbour is paired with one exemplar neighbour (or left unmatched at a
fixed cost); the neighbourhood's cost is the sum.  :func:`best_matches` finds, for every
output stroke, the exemplar stroke whose neighbourhood it matches best, and
:func:`hungarian_cost` is the exact reference it is tested against.
"""

from __future__ import annotations

import threading

import numpy as np

__all__ = [
    "MISSING_NEIGHBOUR_COST",
    "TIE_TOLERANCE",
    "best_matches",
    "match_costs",
    "missing_costs",
    "pack_exemplar",
    "hungarian_cost",
]

# Cost of an output neighbour that has no counterpart in the exemplar neighbourhood: the
# squared mismatch of one spacing.  The paper's one-way matching never pays for exemplar
# neighbours left over, only for output neighbours; without a cap an exemplar stroke with
# neighbours on one side only (the end of a hatch row) could never be matched sensibly.
MISSING_NEIGHBOUR_COST = 1.0

# Matching costs closer than this are a tie for :func:`best_matches`: either may be chosen.
# Costs are sums of a few squared offsets in units of the spacing, O(1), held in float32.
TIE_TOLERANCE = 1e-5


def missing_costs(out_u: np.ndarray, out_valid: np.ndarray) -> np.ndarray:
    """Cost of leaving each output neighbour unmatched.

    :data:`MISSING_NEIGHBOUR_COST` for a neighbour at least one spacing away, rising to
    twice that for a neighbour on top of its centre.  R is by definition the exemplar's
    nearest-neighbour spacing, so a stroke closer than R that nothing in the exemplar
    explains is clutter and must not be free.

    Returns
    -------
    (N, J) float array; zero for invalid slots.
    """
    gap = np.sqrt(out_u[..., 0] ** 2 + out_u[..., 1] ** 2)
    cost = MISSING_NEIGHBOUR_COST * (1.0 + np.maximum(0.0, 1.0 - gap) ** 2)
    return np.where(out_valid, cost, 0.0)


def pack_exemplar(ex_u: np.ndarray, ex_valid: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                    np.ndarray]:
    """Move each exemplar stroke's valid neighbour slots to the front and drop empty columns.

    Returns
    -------
    packed_u : (K, L', 4) float array
    packed_valid : (K, L') bool array
    slot : (K, L') int array, the original slot of each packed column
    """
    order = np.argsort(~ex_valid, axis=1, kind="stable")
    width = max(int(ex_valid.sum(axis=1).max()), 1)
    order = order[:, :width]
    packed_valid = np.take_along_axis(ex_valid, order, axis=1)
    packed_u = np.take_along_axis(ex_u, order[..., None], axis=1)
    return packed_u, packed_valid, order


def match_costs(out_u: np.ndarray, out_valid: np.ndarray, ex_u: np.ndarray,
                ex_valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Matching cost of every output neighbourhood against every exemplar neighbourhood.

    Each valid output neighbour is matched to a distinct exemplar neighbour, or left
    unmatched at its :func:`missing_costs`, minimising the summed squared offset
    difference.

    Parameters
    ----------
    out_u : (N, J, 4) float array; out_valid : (N, J) bool array
    ex_u : (K, L, 4) float array; ex_valid : (K, L) bool array
        Exemplar neighbourhoods, best packed with :func:`pack_exemplar`.

    Returns
    -------
    cost : (N, K) float array
        Summed cost of the matching.
    match : (N, K, J) int array
        Exemplar slot matched to each output neighbour; L means unmatched (or invalid).

    Notes
    -----
    Each output neighbour first takes its cheapest exemplar neighbour.  Where no two take the
    same one this is the optimal assignment (every row at its minimum).  Where they collide
    a greedy pass settles it: the cheapest remaining pair is fixed first, J times.  With at
    most one output neighbour per quadrant collisions are few and the greedy answer is
    within a fraction of a percent of the Hungarian optimum (``tests/test_matching.py``
    measures it against ``scipy.optimize.linear_sum_assignment``).
    """
    n_slots = ex_valid.shape[1]
    part, out_norm, miss = _pair_costs(out_u, out_valid, ex_u, ex_valid)
    cost = _summed(_cheapest(part, out_norm, miss))                          # (N, K)
    match = _cheapest_slots(part.transpose(0, 1, 3, 2), out_norm[:, None],
                            out_valid[:, None], miss[:, None])               # (N, K, J)
    clash = _clashes(match, n_slots)
    if clash.any():
        outs, exs = np.nonzero(clash)
        match[outs, exs], cost[outs, exs] = _settle(part, out_norm, out_valid, miss, outs, exs)
    return cost, match


def _settle(part, out_norm, out_valid, miss, outs: np.ndarray, exs: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """Greedy assignment of output ``outs[p]``'s neighbours to exemplar ``exs[p]``'s.

    Returns the (P, J) matched slots and the (P,) costs, for pairs whose cheapest slots
    collide.
    """
    sub = _pair_block(part, outs, exs).transpose(1, 2, 0) + out_norm[outs, :, None]
    return _greedy_assign(sub, out_valid[outs], miss[outs])


def best_matches(out_u: np.ndarray, out_valid: np.ndarray, ex_u: np.ndarray,
                 ex_valid: np.ndarray, extra: np.ndarray | None = None, *, helper=None,
                 helper_leaves: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each output, the exemplar stroke with the lowest matching cost plus ``extra``.

    The same answer as the argmin of :func:`match_costs` + ``extra`` over exemplar strokes,
    up to pairs within :data:`TIE_TOLERANCE` of each other, with far less work.

    Parameters
    ----------
    out_u, out_valid, ex_u, ex_valid : as for :func:`match_costs`
    extra : (N, K) float array, optional
        Added to the matching cost before choosing (the image term).
    helper : callable (fn, *args) -> object, optional
        Runs ``fn(*args)`` on another thread, whenever that thread is free (for example
        :meth:`core.worker.DaemonWorker.submit`).  The other thread then searches blocks
        of outputs from the last one back while this one searches from the first: the
        same answer, on two cores when the other has time.
    helper_leaves : int
        Blocks the helper leaves to the caller: it stops when no more are left, so that
        work it has queued after its share starts while the caller finishes.

    Returns
    -------
    best : (N,) int array, index of the chosen exemplar stroke
    cost : (N,) float array, its matching cost (without ``extra``)
    match : (N, J) int array, exemplar slot matched to each output neighbour (L: none)

    Notes
    -----
    Every output neighbour at its cheapest exemplar neighbour, collisions ignored, gives a
    lower bound on each pair's cost that is exact where nothing collides.  Each output
    takes the pair with the lowest bound; if its neighbours do not collide there, it costs
    no more than any other pair's bound, hence no more than any other pair's cost, and the
    choice is final.  Only the few outputs whose choice collides settle it greedily, then
    examine the other pairs whose bound, raised for their own collisions
    (:func:`_collision_bound`), is clearly lower than that.

    References
    ----------
    The paper, "Stroke Synthesis" (the neighbourhood similarity and its matching step).
    """
    n, j = out_valid.shape
    right = _exemplar_factor(ex_u, ex_valid)
    best = np.empty(n, np.int64)
    cost = np.empty(n)
    match = np.empty((n, j), np.int64)
    # block by block of outputs (each output's choice is its own): a block's bracket stays
    # in the cache from the product that writes it to the minima that read it
    step = max(_BLOCK_BYTES // (4 * ex_valid.size * max(j, 1)), 16)
    blocks = _Blocks(range(0, n, step), helper_leaves)

    def search(take) -> None:
        """Search the blocks ``take`` hands out until none is left, settling as it goes."""
        clashing, waiting = [], 0
        while True:
            start = take()
            if start is None:
                break
            block = slice(start, min(start + step, n))
            best[block], cost[block], match[block], clash = _best_in_block(
                out_u[block], out_valid[block], ex_u, ex_valid, right,
                None if extra is None else extra[block])
            if clash is not None:
                clashing.append((start + clash[0],) + clash[1:])
                waiting += len(clash[0])
            if waiting >= _SETTLE_ROWS:
                _settle_gathered(clashing, best, cost, match, extra)
                clashing, waiting = [], 0
        if clashing:
            _settle_gathered(clashing, best, cost, match, extra)

    if helper is not None and len(blocks) > 1:
        helper(blocks.helped, search)
    search(blocks.first)
    blocks.finish()
    return best, cost, match


class _Blocks:
    """The blocks of :func:`best_matches`, handed out from the front to the calling thread
    and from the back to a helper thread, each once.

    The helper may start late (its thread busy with other work) or never before the
    caller is done: :meth:`finish` then closes the queue, and waits only for blocks the
    helper took.  The helper leaves the last ``helper_leaves`` blocks to the caller.
    """

    def __init__(self, starts: range, helper_leaves: int = 0):
        self._starts = starts
        self._front, self._back = 0, len(starts)
        self._leaves = helper_leaves
        self._lock = threading.Lock()
        self._closed = False
        self._helping = False
        self._helped = threading.Event()
        self._error: BaseException | None = None

    def __len__(self) -> int:
        return len(self._starts)

    def first(self) -> int | None:
        with self._lock:
            if self._front == self._back:
                return None
            self._front += 1
            return self._starts[self._front - 1]

    def _last(self) -> int | None:
        with self._lock:
            if self._back - self._front <= self._leaves:
                return None
            self._back -= 1
            return self._starts[self._back]

    def helped(self, search) -> None:
        """Run on the helper thread: ``search`` the blocks left at the back."""
        with self._lock:
            if self._closed:
                return
            self._helping = True
        try:
            search(self._last)
        except BaseException as error:       # handed to the caller by finish()
            self._error = error
            with self._lock:                 # and the caller searches no more blocks
                self._front = self._back
        finally:
            self._helped.set()

    def finish(self) -> None:
        """Close the queue, wait for the helper's blocks if it took any, raise its error."""
        with self._lock:
            self._closed = True
            helping = self._helping
        if helping:
            self._helped.wait()
        if self._error is not None:
            raise self._error


def _settle_gathered(clashing: list, best, cost, match, extra) -> None:
    """Settle the colliding choices of a few blocks together, in place: the work per row
    is the same, the calls per block are not, and a few thousand rows' arrays stay in the
    cache."""
    rows, part, out_norm, out_valid, miss, bound = (
        np.concatenate(parts, axis=1 if i == 1 else 0) for i, parts in enumerate(zip(*clashing)))
    best[rows], cost[rows], match[rows] = _settle_clashes(
        part, out_norm, out_valid, miss, bound, best[rows],
        None if extra is None else extra[rows])


def _best_in_block(out_u, out_valid, ex_u, ex_valid, right, extra):
    """:func:`best_matches` of a block of outputs, ``right`` being :func:`_exemplar_factor`,
    before its colliding choices are settled.

    Returns
    -------
    best, cost, match : as :func:`best_matches`, the colliding rows not yet settled
    clash : None, or (rows, part, out_norm, out_valid, miss, bound) of the colliding rows:
        their indices in the block, then :func:`_pair_costs`' arrays and the bound, (L, P,
        J, K), (P, J) and (P, K), for :func:`_settle_clashes`
    """
    n = out_valid.shape[0]
    n_slots = ex_valid.shape[1]
    part, out_norm, miss = _pair_costs(out_u, out_valid, ex_u, ex_valid, right)
    bound = _summed(_cheapest(part, out_norm, miss))                        # (N, K)
    total = bound if extra is None else bound + extra
    best = total.argmin(axis=1)
    cost = bound[np.arange(n), best]
    match = _cheapest_slots(_pair_block(part, np.arange(n), best), out_norm, out_valid, miss)
    rows = np.nonzero(_clashes(match[:, None, :], n_slots)[:, 0])[0]
    if len(rows) == 0:
        return best, cost, match, None
    return best, cost, match, (rows, np.take(part, rows, axis=1), out_norm[rows],
                               out_valid[rows], miss[rows], bound[rows])


def _settle_clashes(part, out_norm, out_valid, miss, bound, best, extra):
    """Settle choices whose neighbours collide, then look at the pairs that could still
    beat them: those whose bound, raised for their own collisions, is clearly lower.

    Parameters
    ----------
    part : (L, P, J, K) float32 array; out_norm, miss : (P, J); out_valid : (P, J) bool
        As :func:`_pair_costs` returns them, for the P outputs to settle.
    bound : (P, K) float array, the collision-blind bound
    best : (P,) int array, their choices
    extra : (P, K) float array or None

    Returns
    -------
    best : (P,) int array; cost : (P,) float array; match : (P, J) int array
    """
    p, k = bound.shape
    n_slots = part.shape[0]
    rows = np.arange(p)
    settled_ex = best
    match, cost = _settle(part, out_norm, out_valid, miss, rows, settled_ex)
    threshold = cost if extra is None else cost + extra[rows, settled_ex]
    raised = _collision_bound(part, out_norm, out_valid, miss, bound)      # (P, K)
    if extra is not None:
        raised += extra
    # a pair within TIE_TOLERANCE of the settled choice cannot beat it by more; many do
    # tie (exemplar strokes of a regular hatch have the same neighbourhood), and settling
    # them all would cost most of the matching time
    challenge = raised < threshold[:, None] - TIE_TOLERANCE
    challenge[rows, settled_ex] = False
    rival_out, rival_ex = np.nonzero(challenge)          # output, exemplar stroke
    if len(rival_out) == 0:
        return settled_ex, cost, match
    totals = np.full(challenge.shape, np.inf)
    totals[rows, settled_ex] = threshold
    # each rival's own cost: exact where its neighbours do not collide, else settled
    rival_match = _cheapest_slots(_pair_block(part, rival_out, rival_ex), out_norm[rival_out],
                                  out_valid[rival_out], miss[rival_out])
    rival_cost = bound[rival_out, rival_ex]
    clash = _clashes(rival_match[:, None, :], n_slots)[:, 0]
    if clash.any():
        rival_match[clash], rival_cost[clash] = _settle(
            part, out_norm, out_valid, miss, rival_out[clash], rival_ex[clash])
    totals[rival_out, rival_ex] = rival_cost if extra is None else \
        rival_cost + extra[rival_out, rival_ex]
    # every pair left out has a raised bound, hence a cost, above the threshold
    winner = totals.argmin(axis=1)
    moved = np.nonzero(winner != settled_ex)[0]
    rival_index = np.full((p, k), -1, np.int64)
    rival_index[rival_out, rival_ex] = np.arange(len(rival_out))
    chosen = rival_index[moved, winner[moved]]
    best = settled_ex.copy()
    best[moved] = winner[moved]
    cost[moved] = rival_cost[chosen]
    match[moved] = rival_match[chosen]
    return best, cost, match


def _collision_bound(part: np.ndarray, out_norm: np.ndarray, out_valid: np.ndarray,
                     miss: np.ndarray, bound: np.ndarray) -> np.ndarray:
    """A lower bound on each pair's matching cost that accounts for its collisions.

    Where several output neighbours have the same cheapest exemplar slot, at most one of
    them keeps it; each other pays at least its second cheapest option (another slot, or
    unmatched).  So the bound rises by the gains (second minus first) of every colliding
    neighbour but the one with the largest gain, slot by slot.  No assignment, greedy or
    optimal, costs less.

    Parameters
    ----------
    part : (L, P, J, K) float32 array; out_norm, miss : (P, J); out_valid : (P, J) bool
        As :func:`_pair_costs` returns them, for a few outputs.
    bound : (P, K) float array, the collision-blind bound of the same pairs

    Returns
    -------
    (P, K) float array
    """
    n_slots = part.shape[0]
    norm = out_norm[:, :, None]
    # the cheapest and second cheapest slot, one slot at a time into reused arrays: of a
    # slot's cost and the cheapest so far, the larger is a runner-up and the smaller the
    # new cheapest (ties keep the earlier slot)
    first = part[0] + norm                                                   # (P, J, K)
    second = np.full_like(first, np.inf) if n_slots == 1 else None
    slot = np.zeros(first.shape, np.int8)
    value = np.empty_like(first)
    better = np.empty(first.shape, bool)
    for col in range(1, n_slots):
        np.add(part[col], norm, out=value)
        np.less(value, first, out=better)
        if second is None:
            second = np.maximum(first, value)
        else:
            np.minimum(second, np.maximum(first, value), out=second)
        np.minimum(first, value, out=first)
        np.copyto(slot, col, where=better)
    cap = miss[:, :, None]
    matched = ~(first > cap) & out_valid[:, :, None]
    gain = np.where(matched, np.minimum(second, cap) - np.maximum(first, 0.0), 0.0)
    raised = bound + gain.sum(axis=1)
    # the largest gain per slot, as J - 1 elementwise maxima of contiguous (P, K) slices
    # (a reduction over the middle axis cost about a fifth more); an unmatched
    # neighbour's gain is zero, so it cannot raise a slot's largest
    for col in range(n_slots):
        held = np.where(slot == col, gain, np.float32(0.0))
        largest = held[:, 0].copy()
        for j in range(1, held.shape[1]):
            np.maximum(largest, held[:, j], out=largest)
        raised -= largest
    return raised


def _summed(nearest: np.ndarray) -> np.ndarray:
    """(N, K) float64 sum over the J axis of an (N, J, K) array, by J adds (no reduction)."""
    total = nearest[:, 0].astype(np.float64)
    for slot in range(1, nearest.shape[1]):
        total += nearest[:, slot]
    return total


def _cheapest(part: np.ndarray, out_norm: np.ndarray, miss: np.ndarray) -> np.ndarray:
    """(N, J, K) cost of each output neighbour at its cheapest exemplar slot, or unmatched.

    ``part``, ``out_norm`` and ``miss`` as :func:`_pair_costs` returns them.
    """
    # pairwise minimum over the few slots, each a contiguous block
    nearest = part[0].copy()
    for slot in range(1, part.shape[0]):
        np.minimum(nearest, part[slot], out=nearest)
    nearest += out_norm[:, :, None]
    np.maximum(nearest, 0.0, out=nearest)       # rounding can dip just below zero
    np.minimum(nearest, miss[:, :, None], out=nearest)
    return nearest


def _cheapest_slots(block: np.ndarray, out_norm: np.ndarray, out_valid: np.ndarray,
                    miss: np.ndarray) -> np.ndarray:
    """Cheapest exemplar slot of each output neighbour, L where it stays unmatched.

    ``block`` is (L, ..., J), a selection of :func:`_pair_costs`' bracket (see
    :func:`_pair_block`); ``out_norm``, ``out_valid`` and ``miss`` broadcast against
    (..., J).  Returns an int64 array (..., J).
    """
    # a running minimum over the few slots, each a contiguous block
    lowest = block[0].copy()
    slot = np.zeros(lowest.shape, np.int64)
    for col in range(1, block.shape[0]):
        better = block[col] < lowest
        np.copyto(lowest, block[col], where=better)
        slot[better] = col
    lowest += out_norm
    slot[(lowest > miss) | ~out_valid] = block.shape[0]
    return slot


# OpenBLAS runs a product on one thread only when M * N * K is at most this; above it, it
# wakes a second thread that would compete with the correction term's worker for the
# second core, so the products are split into blocks below it.
_SINGLE_THREAD_PRODUCT = 65536 * 4


# Colliding rows best_matches settles at once: (L, P, J, K) float32 brackets of about 1 MB
# for the exemplars a fill has (L = 3, K = 12), and the settling's temporaries of the same
# order, stay in the L2 cache.
_SETTLE_ROWS = 2048


# Bytes of the float32 bracket of one block of best_matches: a few blocks fit in the L2
# cache between the product that writes the bracket and the minima that read it.
_BLOCK_BYTES = 1 << 20


def _exemplar_factor(ex_u: np.ndarray, ex_valid: np.ndarray) -> np.ndarray:
    """(L, 5, K) float32 right factor of :func:`_pair_costs`' product: [-2 b, |b|^2]."""
    k, n_slots, _ = ex_u.shape
    # float32 halves the memory traffic of the largest array of an iteration; offsets are
    # O(1), so single precision loses nothing that matters.  1e30, not inf, for an invalid
    # slot: a BLAS kernel need not keep inf intact.
    ex32 = ex_u.astype(np.float32)
    right = np.empty((n_slots, 5, k), np.float32)
    right[:, :4] = -2.0 * ex32.transpose(1, 2, 0)
    right[:, 4] = np.where(ex_valid.T, (ex32 ** 2).sum(axis=2).T, np.float32(1e30))
    return right


def _pair_costs(out_u, out_valid, ex_u, ex_valid, right=None):
    """Squared difference of every output neighbour with every exemplar neighbour, in parts.

    |a - b|^2 = |a|^2 + (|b|^2 - 2 a.b), and the bracket for all pairs is a matrix product
    of [a, 1] with [-2 b, |b|^2] (``right``: :func:`_exemplar_factor`, made here if not
    given).  |a|^2 is the same for every exemplar slot, so it is added only after the
    cheapest slot is found.

    Returns
    -------
    part : (L, N, J, K) float32 array
        ``part[l, n, j, k]`` = |ex_u[k, l]|^2 - 2 out_u[n, j] . ex_u[k, l]; 1e30 where the
        exemplar slot is invalid.  Slot first, exemplar stroke last: the cheapest slot is an
        elementwise minimum of L contiguous blocks.
    out_norm : (N, J) float32 array, |out_u[n, j]|^2
    miss : (N, J) float32 array, :func:`missing_costs`
    """
    n, j, _ = out_u.shape
    k, n_slots, _ = ex_u.shape
    miss = missing_costs(out_u, out_valid).astype(np.float32)
    if right is None:
        right = _exemplar_factor(ex_u, ex_valid)
    left = np.ones((n * j, 5), np.float32)
    left[:, :4] = out_u.reshape(n * j, 4)
    out_norm = np.einsum("ij,ij->i", left[:, :4], left[:, :4]).reshape(n, j)
    part = np.empty((n_slots, n * j, k), np.float32)
    step = max(_SINGLE_THREAD_PRODUCT // (5 * k), 1)
    for slot in range(n_slots):
        for start in range(0, n * j, step):
            np.matmul(left[start:start + step], right[slot], out=part[slot, start:start + step])
    return part.reshape(n_slots, n, j, k), out_norm, miss


def _pair_block(part: np.ndarray, rows: np.ndarray, ks: np.ndarray) -> np.ndarray:
    """(L, P, J) bracket of output ``rows[p]`` against exemplar stroke ``ks[p]``."""
    n_slots, n, j, k = part.shape
    # one flat gather rather than fancy indexing on two separated axes
    flat = (rows[:, None] * j + np.arange(j)) * k + ks[:, None]            # (P, J)
    return np.take(part.reshape(n_slots, n * j * k), flat, axis=1)


def _clashes(match: np.ndarray, unmatched: int) -> np.ndarray:
    """(N, K) bool: True where two output neighbours took the same exemplar slot."""
    j = match.shape[2]
    clash = np.zeros(match.shape[:2], bool)
    for a in range(j):
        ma = match[:, :, a]
        for b in range(a + 1, j):
            clash |= (ma == match[:, :, b]) & (ma < unmatched)
    return clash


def _greedy_assign(sq: np.ndarray, row_valid: np.ndarray,
                   miss: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Greedy assignment for small problems: fix the cheapest free pair, repeat.

    Parameters
    ----------
    sq : (P, J, L) float array, at least ``miss`` where not allowed
    row_valid : (P, J) bool array
    miss : (P, J) float array, cost of leaving a row unmatched

    Returns
    -------
    match : (P, J) int array, L for unmatched; cost : (P,) float array
    """
    p, j, n_slots = sq.shape
    work = np.where(row_valid[:, :, None] & (sq < miss[:, :, None]), sq, np.float32(np.inf))
    match = np.full((p, j), n_slots, np.int64)
    cost = miss.sum(axis=1, dtype=np.float64)
    rows = np.arange(p)
    for _ in range(j):
        flat = work.reshape(p, j * n_slots).argmin(axis=1)
        r, c = np.divmod(flat, n_slots)
        value = work[rows, r, c]
        ok = np.isfinite(value)
        if not ok.any():
            break
        match[rows[ok], r[ok]] = c[ok]
        cost[ok] += value[ok].astype(np.float64) - miss[rows[ok], r[ok]]
        work[rows[ok], r[ok], :] = np.inf
        work[rows[ok], :, c[ok]] = np.inf
    return match, cost


def hungarian_cost(out_u: np.ndarray, out_valid: np.ndarray, ex_u: np.ndarray,
                   ex_valid: np.ndarray) -> np.ndarray:
    """Exact matching cost with ``scipy.optimize.linear_sum_assignment``, one pair at a time.

    The same problem as :func:`match_costs` (each output neighbour may stay unmatched at its
    :func:`missing_costs`), solved exactly; slow, for tests and benchmarks.

    Returns
    -------
    (N, K) float array
    """
    from scipy.optimize import linear_sum_assignment  # a test and benchmark reference only

    n, k = len(out_u), len(ex_u)
    cost = np.zeros((n, k))
    miss = missing_costs(out_u, out_valid)
    for o in range(n):
        rows = out_u[o][out_valid[o]]
        if len(rows) == 0:
            continue
        for i in range(k):
            cols = ex_u[i][ex_valid[i]]
            sq = ((rows[:, None, :] - cols[None, :, :]) ** 2).sum(axis=2)
            pad = np.tile(miss[o][out_valid[o]][:, None], (1, len(rows)))
            full = np.concatenate([sq, pad], axis=1)
            r, c = linear_sum_assignment(full)
            cost[o, i] = full[r, c].sum()
    return cost
