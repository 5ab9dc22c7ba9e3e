// Layered-field growth: one explicit step, one work-item per vertex.
// Same update as core/fields/numpy_backend.py (see its docstring for the model); the state
// is the slot layout of core/fields/state.py: K (cell, value) slots per vertex, sorted by
// value (largest first, ties: smaller cell first), empty slots (-1, 0) at the end.
// Build options: -DK=<slots> -DREAL=float|double

#ifndef K
#define K 4
#endif
#ifndef REAL
#define REAL float
#endif
#define MAXC 16

typedef REAL real;

static void copy_vertex(const int v, __global const int* ids_in, __global const real* vals_in,
                        __global const real* base_in, __global int* ids_out,
                        __global real* vals_out, __global real* base_out)
{
    for (int s = 0; s < K; ++s) {
        ids_out[v * K + s] = ids_in[v * K + s];
        vals_out[v * K + s] = vals_in[v * K + s];
    }
    base_out[v] = base_in[v];
}

__kernel void grow_step(
    const int n,
    __global const int* indptr, __global const int* indices, __global const real* weights,
    __global const real* degree, __global const real* mass,
    __global const int* ids_in, __global const real* vals_in, __global const real* base_in,
    __global int* ids_out, __global real* vals_out, __global real* base_out,
    __global const int* pinned, __global const uchar* movable,
    const real dt, const real mu, const real penalty, const real half_a2, const real contact,
    const real drop, const real change_tol, const real base_tol,
    __global int* flags)   // [0] some vertex moved, [1] a change > change_tol, [2] base > base_tol
{
    const int v = get_global_id(0);
    if (v >= n) return;

    const int pin = pinned[v];
    if (pin >= 0) {
        ids_out[v * K] = pin;
        vals_out[v * K] = (real)1;
        for (int s = 1; s < K; ++s) { ids_out[v * K + s] = -1; vals_out[v * K + s] = (real)0; }
        base_out[v] = (real)0;
        return;
    }

    const real bv = base_in[v];
    const int start = indptr[v], end = indptr[v + 1];
    int base_near = bv > (real)0, cell_near = bv < (real)1;
    for (int e = start; e < end; ++e) {
        const real bu = base_in[indices[e]];
        base_near |= bu > (real)0;
        cell_near |= bu < (real)1;
    }
    if (!(base_near && cell_near) || !movable[v]) {
        copy_vertex(v, ids_in, vals_in, base_in, ids_out, vals_out, base_out);
        if (bv > base_tol) flags[2] = 1;
        return;
    }
    flags[0] = 1;

    int cid[MAXC];
    real cphi[MAXC], csig[MAXC];
    int nc = 0;
    for (int s = 0; s < K; ++s) {
        const int c = ids_in[v * K + s];
        if (c < 0) break;
        cid[nc] = c; cphi[nc] = vals_in[v * K + s]; csig[nc] = (real)0; ++nc;
    }
    real sb = (real)0;
    for (int e = start; e < end; ++e) {
        const int u = indices[e];
        const real w = weights[e];
        sb += w * base_in[u];
        for (int s = 0; s < K; ++s) {
            const int c = ids_in[u * K + s];
            if (c < 0) break;
            int j = 0;
            while (j < nc && cid[j] != c) ++j;
            if (j == nc) {
                if (nc == MAXC) continue;
                cid[nc] = c; cphi[nc] = (real)0; csig[nc] = (real)0; ++nc;
            }
            csig[j] += w * vals_in[u * K + s];
        }
    }

    const real dv = degree[v], mv = mass[v];
    const real lap_b = (dv * bv - sb) / mv;
    const real rate_scale = mu / (real)(nc + 1);
    real sum_rate = (real)0, change = (real)0;
    for (int j = 0; j < nc; ++j) {
        const real phi = cphi[j];
        const real lap = (dv * phi - csig[j]) / mv;
        const real rate = rate_scale * (penalty * (phi - bv) - half_a2 * (lap - lap_b)
                                        + contact * sqrt(phi * bv));
        real np = clamp(phi + dt * rate, (real)0, (real)1);
        if (np < drop) np = (real)0;
        change = fmax(change, fabs(np - phi));
        cphi[j] = np;
        sum_rate += rate;
    }
    real nb = clamp(bv - dt * sum_rate, (real)0, (real)1);
    if (nb < drop) nb = (real)0;
    change = fmax(change, fabs(nb - bv));

    // insertion sort by value descending, ties by cell id ascending
    for (int i = 1; i < nc; ++i) {
        const int ci = cid[i];
        const real pi = cphi[i];
        int j = i - 1;
        while (j >= 0 && (cphi[j] < pi || (cphi[j] == pi && cid[j] > ci))) {
            cid[j + 1] = cid[j]; cphi[j + 1] = cphi[j]; --j;
        }
        cid[j + 1] = ci; cphi[j + 1] = pi;
    }
    int kept = 0;
    real total = nb;
    while (kept < K && kept < nc && cphi[kept] > (real)0) { total += cphi[kept]; ++kept; }
    if (total <= (real)0) { nb = (real)1; total = (real)1; }
    const real inv = (real)1 / total;
    for (int s = 0; s < K; ++s) {
        if (s < kept) { ids_out[v * K + s] = cid[s]; vals_out[v * K + s] = cphi[s] * inv; }
        else { ids_out[v * K + s] = -1; vals_out[v * K + s] = (real)0; }
    }
    base_out[v] = nb * inv;
    if (change > change_tol) flags[1] = 1;
    if (nb * inv > base_tol) flags[2] = 1;
}
