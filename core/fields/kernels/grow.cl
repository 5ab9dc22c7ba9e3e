// Layered-field growth on a work list, one work-item per listed vertex.
// Same update as core/fields/numpy_backend.py (its docstring states the model); the state is
// the slot layout of core/fields/state.py: K (cell, value) slots per vertex, sorted by value
// (largest first, ties: smaller cell first), empty slots (-1, 0) at the end.
//
// A step is two kernels. grow_step computes the new values of the listed vertices from the
// current state into scratch arrays (reads only the state). commit writes the vertices that
// changed back into the state and lists their stencils (the vertex and its neighbours) as the
// next step's work list; a vertex whose stencil did not change would compute the same values
// again, so the list holds exactly the vertices that can move, and an empty list means the
// fields are stationary. Only the moving fronts cost anything.
// Build options: -DK=<slots> -DREAL=float|double

#ifndef K
#define K 4
#endif
#ifndef REAL
#define REAL float
#endif
#define MAXC 16

typedef REAL real;

// The step's arguments; flags: [0] some vertex moved, [1] a change > change_tol,
// [2] base > base_tol, [3] base > stall_base, [4] a change > stall_change
#define STEP_PARAMS \
    __global const int* indptr, __global const int* indices, __global const real* weights, \
    __global const real* degree, __global const real* stiff_degree, __global const real* mass, \
    __global const int* ids, __global const real* vals, __global const real* base, \
    __global int* ids_new, __global real* vals_new, __global real* base_new, \
    __global uchar* changed, \
    __global const int* pinned, __global const uchar* movable, __global const uchar* frozen, \
    const real dt, const real mu, const real penalty, const real half_a2, const real contact, \
    const real drop, const real change_tol, const real base_tol, const real stall_base, \
    const real stall_change, \
    __global int* flags
#define STEP_ARGS indptr, indices, weights, degree, stiff_degree, mass, ids, vals, base, ids_new, vals_new, \
    base_new, changed, pinned, movable, frozen, dt, mu, penalty, half_a2, contact, drop, \
    change_tol, base_tol, stall_base, stall_change, flags

static void step_one(const int i, __global const int* worklist, STEP_PARAMS)
{
    const int v = worklist[i];
    changed[i] = 0;
    if (pinned[v] >= 0 || !movable[v]) return;

    const real bv = base[v];
    const int start = indptr[v], end = indptr[v + 1];
    int base_near = bv > (real)0, cell_near = bv < (real)1;
    for (int e = start; e < end; ++e) {
        const real bu = base[indices[e]];
        base_near |= bu > (real)0;
        cell_near |= bu < (real)1;
    }
    if (!(base_near && cell_near)) {
        if (bv > base_tol) flags[2] = 1;
        if (bv > stall_base) flags[3] = 1;
        return;
    }

    int cid[MAXC];
    real cphi[MAXC], csig[MAXC];
    uchar cfix[MAXC];
    int nc = 0;
    for (int s = 0; s < K; ++s) {
        const int c = ids[v * K + s];
        if (c < 0) break;
        cid[nc] = c; cphi[nc] = vals[v * K + s]; csig[nc] = (real)0; cfix[nc] = frozen[c]; ++nc;
    }
    real sb = (real)0;
    for (int e = start; e < end; ++e) {
        const int u = indices[e];
        const real w = weights[e];
        sb += w * base[u];
        for (int s = 0; s < K; ++s) {
            const int c = ids[u * K + s];
            if (c < 0) break;
            int j = 0;
            while (j < nc && cid[j] != c) ++j;
            if (j == nc) {
                if (nc == MAXC || frozen[c]) continue;  // a frozen cell cannot enter a vertex
                cid[nc] = c; cphi[nc] = (real)0; csig[nc] = (real)0; cfix[nc] = 0; ++nc;
            }
            csig[j] += w * vals[u * K + s];
        }
    }

    // explicit terms, then each vertex's own Laplacian term implicitly with the partition of
    // unity (closed form; see numpy_backend.py). Frozen cells keep their share.
    const real dv = degree[v];
    const real rate_scale = mu / (real)(nc + 1);
    const real kappa = rate_scale * half_a2 / mass[v];
    const real stiff = stiff_degree[v];
    const real coupling = dt * kappa * stiff;
    const real explicit_degree = dv - stiff;
    real sum_explicit = (real)0, frozen_share = (real)0;
    int n_free = 0;
    for (int j = 0; j < nc; ++j) {
        const real phi = cphi[j];
        if (cfix[j]) { frozen_share += phi; continue; }
        const real ex = phi + dt * (rate_scale * (penalty * (phi - bv) + contact * sqrt(phi * bv))
                                    + kappa * (csig[j] - sb - explicit_degree * (phi - bv)));
        csig[j] = ex;
        sum_explicit += ex;
        ++n_free;
    }
    const real room = (real)1 - frozen_share;
    const real total_free = (sum_explicit + (real)n_free * coupling * room)
                            / ((real)1 + coupling * (real)(1 + n_free));
    const real nb_raw = room - total_free;
    real nb = clamp(nb_raw, (real)0, (real)1);
    for (int j = 0; j < nc; ++j) {
        if (cfix[j]) continue;
        real np = clamp((csig[j] + coupling * nb_raw) / ((real)1 + coupling), (real)0, (real)1);
        if (np < drop) np = (real)0;
        cphi[j] = np;
    }
    if (nb < drop) nb = (real)0;

    // keep frozen cells, then the largest others, K in all: sort by (frozen first, value
    // descending, cell ascending), cut at K, then sort the kept ones by (value, cell)
    for (int a = 1; a < nc; ++a) {
        const int ca = cid[a];
        const real pa = cphi[a];
        const uchar fa = cfix[a];
        int j = a - 1;
        while (j >= 0 && ((cfix[j] < fa) || (cfix[j] == fa && (cphi[j] < pa || (cphi[j] == pa && cid[j] > ca))))) {
            cid[j + 1] = cid[j]; cphi[j + 1] = cphi[j]; cfix[j + 1] = cfix[j]; --j;
        }
        cid[j + 1] = ca; cphi[j + 1] = pa; cfix[j + 1] = fa;
    }
    int kept = 0;
    real fixed = (real)0, movable_total = nb;
    while (kept < K && kept < nc && cphi[kept] > (real)0) {
        if (cfix[kept]) fixed += cphi[kept]; else movable_total += cphi[kept];
        ++kept;
    }
    for (int a = 1; a < kept; ++a) {
        const int ca = cid[a];
        const real pa = cphi[a];
        const uchar fa = cfix[a];
        int j = a - 1;
        while (j >= 0 && (cphi[j] < pa || (cphi[j] == pa && cid[j] > ca))) {
            cid[j + 1] = cid[j]; cphi[j + 1] = cphi[j]; cfix[j + 1] = cfix[j]; --j;
        }
        cid[j + 1] = ca; cphi[j + 1] = pa; cfix[j + 1] = fa;
    }
    const real target = (real)1 - fixed;
    real scale = (real)1;
    if (movable_total <= (real)0) nb = target;
    else scale = target / movable_total;
    int differs = 0;
    real change = fabs(nb * scale - bv);
    for (int s = 0; s < K; ++s) {
        const int c = s < kept ? cid[s] : -1;
        const real x = s < kept ? (cfix[s] ? cphi[s] : cphi[s] * scale) : (real)0;
        ids_new[i * K + s] = c;
        vals_new[i * K + s] = x;
        differs |= (c != ids[v * K + s]) | (x != vals[v * K + s]);
    }
    // the largest change of any cell's value (a cell missing counts as 0)
    for (int s = 0; s < K; ++s) {
        const int c = ids_new[i * K + s], co = ids[v * K + s];
        real was = (real)0, now = (real)0;
        for (int t = 0; t < K; ++t) {
            if (c >= 0 && ids[v * K + t] == c) was = vals[v * K + t];
            if (co >= 0 && ids_new[i * K + t] == co) now = vals_new[i * K + t];
        }
        if (c >= 0) change = fmax(change, fabs(vals_new[i * K + s] - was));
        if (co >= 0) change = fmax(change, fabs(vals[v * K + s] - now));
    }
    base_new[i] = nb * scale;
    differs |= base_new[i] != bv;
    changed[i] = (uchar)differs;
    if (differs) flags[0] = 1;
    if (change > change_tol) flags[1] = 1;
    if (change > stall_change) flags[4] = 1;
    if (nb * scale > base_tol) flags[2] = 1;
    if (nb * scale > stall_base) flags[3] = 1;
}

// Work-items stride over the list (the list's length lives on the device: counts[cur], and the
// step's id in counts[2]), so the host launches a fixed number of work-items with arguments
// set once and never waits for the device between steps.
__kernel void grow_step(__global int* counts, const int cur, __global const int* worklist, STEP_PARAMS)
{
    const int count = counts[cur];
    const int stride = get_global_size(0);
    if (get_global_id(0) == 0) { counts[1 - cur] = 0; counts[2] += 1; }  // counts[2]: step id
    for (int i = get_global_id(0); i < count; i += stride)
        step_one(i, worklist, STEP_ARGS);
}

static void commit_one(
    const int i, __global const int* worklist,
    __global const int* indptr, __global const int* indices,
    __global const int* ids_new, __global const real* vals_new, __global const real* base_new,
    __global const uchar* changed,
    __global int* ids, __global real* vals, __global real* base,
    __global int* stamp, const int step,
    __global int* next_list, __global int* next_count)
{
    if (!changed[i]) return;
    const int v = worklist[i];
    for (int s = 0; s < K; ++s) {
        ids[v * K + s] = ids_new[i * K + s];
        vals[v * K + s] = vals_new[i * K + s];
    }
    base[v] = base_new[i];
    if (atomic_xchg(&stamp[v], step) != step) next_list[atomic_inc(next_count)] = v;
    for (int e = indptr[v]; e < indptr[v + 1]; ++e) {
        const int u = indices[e];
        if (atomic_xchg(&stamp[u], step) != step) next_list[atomic_inc(next_count)] = u;
    }
}

__kernel void commit(
    __global int* counts, const int cur, __global const int* worklist,
    __global const int* indptr, __global const int* indices,
    __global const int* ids_new, __global const real* vals_new, __global const real* base_new,
    __global const uchar* changed,
    __global int* ids, __global real* vals, __global real* base,
    __global int* stamp, __global int* next_list)
{
    const int count = counts[cur];
    const int step = counts[2];
    const int stride = get_global_size(0);
    for (int i = get_global_id(0); i < count; i += stride)
        commit_one(i, worklist, indptr, indices, ids_new, vals_new, base_new, changed, ids, vals, base,
                   stamp, step, next_list, &counts[1 - cur]);
}

