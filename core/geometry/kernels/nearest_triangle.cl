// Distance from each point to the nearest of its candidate triangles (double precision).
//
// points     (p, 3)  mm
// candidates (r, k)  triangle indices, -1 where a candidate does not count
// rows       (p,)    the row of candidates each point uses
// triangles  (m, 9)  corners a, b, c, mm
// out        (p,)    mm; INFINITY where no candidate counts
//
// The nearest point on a triangle comes from the Voronoi region of the triangle that the point
// projects into (a corner, an edge or the face), found from six dot products, as in the numpy
// reference core.distance.triangle_distance.
#pragma OPENCL EXTENSION cl_khr_fp64 : enable

static double squared_distance(double3 p, double3 a, double3 b, double3 c) {
    double3 ab = b - a, ac = c - a;
    double3 ap = p - a, bp = p - b, cp = p - c;
    double d1 = dot(ab, ap), d2 = dot(ac, ap);
    double d3 = dot(ab, bp), d4 = dot(ac, bp);
    double d5 = dot(ab, cp), d6 = dot(ac, cp);
    double va = d3 * d6 - d5 * d4, vb = d5 * d2 - d1 * d6, vc = d1 * d4 - d3 * d2;
    double v, w;
    if (d1 <= 0.0 && d2 <= 0.0) { v = 0.0; w = 0.0; }                        // corner a
    else if (d3 >= 0.0 && d4 <= d3) { v = 1.0; w = 0.0; }                    // corner b
    else if (d6 >= 0.0 && d5 <= d6) { v = 0.0; w = 1.0; }                    // corner c
    else if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) { v = d1 / (d1 - d3); w = 0.0; }          // edge ab
    else if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) { v = 0.0; w = d2 / (d2 - d6); }          // edge ac
    else if (va <= 0.0 && d4 >= d3 && d5 >= d6) {                                          // edge bc
        double t = (d4 - d3) / ((d4 - d3) + (d5 - d6)); v = 1.0 - t; w = t;
    } else { double total = va + vb + vc; v = vb / total; w = vc / total; }   // face
    double3 e = p - (a + v * ab + w * ac);
    return dot(e, e);
}

__kernel void nearest_triangle(const int n, const int k, __global const double *points,
                               __global const int *candidates, __global const int *rows,
                               __global const double *triangles,
                               __global double *out) {
    for (int i = get_global_id(0); i < n; i += get_global_size(0)) {
        double3 p = vload3(i, points);
        double best = INFINITY;
        for (int j = 0; j < k; ++j) {
            int t = candidates[(long)rows[i] * k + j];
            if (t < 0) continue;
            __global const double *q = triangles + 9 * (long)t;
            best = fmin(best, squared_distance(p, vload3(0, q), vload3(1, q), vload3(2, q)));
        }
        out[i] = sqrt(best);
    }
}
