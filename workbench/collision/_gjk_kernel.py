"""The narrow phase of the proximity layer, compiled: GJK distance between convex shapes (numba, cached).

``proximity.near_witnesses`` used to call coal once per broad-phase candidate from Python: a binding call and
three result reads, about 1.7 µs a pair on the reference VM, most of it the crossing into C++ and back, while
the floor's ``pin.computeDistances`` loops over every pair in C++. ``candidates_distances`` runs the whole loop
over the candidates in one call instead, for the pairs whose two sides are both shapes it knows: polytopes (the
robot's convex hulls, boxes) and cylinders and spheres (every MotionBenchMaker problem has cylinders).

The algorithm is Gilbert, Johnson and Keerthi's (1988) on the Minkowski difference A - B, with the closest
point of each simplex found by Voronoi regions (Ericson, Real-Time Collision Detection, 5.1.5 and 5.1.6). On
polytopes it ends in finitely many iterations, when the support point in the direction of the origin is no
closer than the current point, to 1e-11 relative plus 1e-10 m (coal's gjk_tolerance, which the world sets); on
a curved side it converges to that same tolerance, as coal's GJK does there.
Anything it cannot answer exactly goes back to coal (status ``FALLBACK``): a pair it cannot certify separated
by more than 1 nm (penetration or contact: the signed distance inside needs EPA), a pair with another shape,
or no convergence in ``MAX_ITERATIONS``. ``pair_distances`` also says which of those pairs GJK certified in
contact (a boolean collision test needs no more). The start is the difference of the two shapes' origins, a
function of the configuration only, so a plan never depends on what was computed before it.

tests/test_gjk_kernel.py compares every result with coal's on random configurations of the scenes, among random
boxes, cylinders and spheres and small scanned hulls, and near contact (a pair within nanometres of touching,
either side): distances to 1e-9 m, normals to 1e-6 (5e-4 on a curved side, where a distance tolerance of 1e-10
m leaves the direction uncertain by about sqrt(2e-10 m / radius)), witness points to 10 µm (they slide along
nearly parallel faces), and never a penetration reported as a separation.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from workbench.collision._shape_kinds import BOX, CLOUD, CYLINDER, DOP_DIRECTIONS, OTHER, POINTS, SCAN_VERTICES, SPHERE  # noqa: F401

DOP = np.array(DOP_DIRECTIONS)  # (26, 3), a global: numba freezes it into the compiled code

OK, FALLBACK, BEYOND = 0, 1, 2  # a pair's outcome: its distance, coal's, or not within d_i (not kept)
MAX_ITERATIONS = 64
# GJK's bounds at a support point w in the direction -v: v.w / |v| <= distance <= |v|. It stops when
#   |v|^2 - v.w <= REL_TOLERANCE |v|^2 + ABS_TOLERANCE_M |v|,
# so the distance is |v| to within REL_TOLERANCE |v| + ABS_TOLERANCE_M, and only when the lower bound
# v.w / |v| is above CONTACT_M: a pair it cannot certify separated goes to coal.
REL_TOLERANCE = 1e-11
ABS_TOLERANCE_M = 1e-10  # the rounding of the simplex's closest point; coal's own gjk_tolerance
CONTACT_M = 1e-9
NO_PROGRESS_REL = 1e-9  # the no-progress exit accepts |v| only within this relative gap (else coal)
CONTACT_M2 = CONTACT_M * CONTACT_M


# Explicit signatures: compiled (or loaded from numba's disk cache) at import, like the other kernels, so that
# no plan's clock runs while the GJK compiles (tens of seconds from scratch).
_ARGS = ("float64[:, :, :], int64[:], int64[:], int64[:], int64[:], float64[:, :, :], int64[:], float64[:, :], "
         "float64[:, :], int64[:], int64[:], int64[:], int64[:], float64[:, :], float64[:, :], float64[:, :], int64[:], "
         "float64")
_SIG_PAIRS = ("Tuple((int64[:], float64[:], float64[:, :], float64[:, :], int64[:], boolean[:]))(" + _ARGS
              + ", boolean)")
_SIG_CANDIDATES = "Tuple((int64[:], float64[:], float64[:, :], float64[:, :], int64[:]))(" + _ARGS + ")"


@njit(_SIG_PAIRS, cache=True)
def pair_distances(H, cand, pair_g1, pair_g2, geom_joint, geom_M, geom_kind, geom_half, verts, nb_off, nbrs,
                   vert_off, vert_cnt, dop, box, block, block_start, d_i, first_contact):
    """``candidates_distances`` and, aligned with the pairs left to coal, whether GJK certified each one in
    contact (``left_hit``: the origin inside a simplex of A - B, or within ``CONTACT_M`` of one: the two
    shapes are closer than 1 nm or intersect). A boolean collision test (``_cell_kernel``) needs no more;
    the signed distance of such a pair still needs coal's EPA. With ``first_contact`` the loop ends at the
    first pair certified in contact (the last one left): a collision test needs no other pair.

    One function on purpose: numba maintains a reference count for every array passed to another compiled
    function, two atomic operations per array per call, which cost more than GJK's arithmetic. The helpers
    below are closures, which numba inlines, over the scratch arrays of this call:
      S (12, 3): rows 0-3 the simplex's points w = a - b of A - B, rows 4-7 their support points a on shape 1,
                 rows 8-11 b on shape 2;
      L (12,):   the simplex's barycentric weights L[0:4], a candidate's L[4:8], a tetrahedron face's L[8:12];
      R (2, 3, 3), T (2, 3): the two shapes' world placements."""
    N = cand.shape[0]
    keep = np.empty(N, np.int64)
    dist = np.empty(N)
    p1 = np.empty((N, 3))
    normal = np.empty((N, 3))
    left = np.empty(N, np.int64)
    left_hit = np.zeros(N, np.bool_)
    S = np.empty((12, 3))
    L = np.zeros(12)
    R = np.empty((2, 3, 3))
    T = np.empty((2, 3))
    gs = np.empty(2, np.int64)
    hint = np.empty(2, np.int64)
    W = np.empty((2, 6))  # a pair's answer: robot-side witness point, unit normal
    A = np.empty((3, 3))  # a cloud pair: shape 1's frame from the tile's
    bt = np.empty(3)
    cube = np.empty(26)  # a cloud pair: a voxel cube's support along each DOP direction, in shape 1's frame
    tile = np.empty(26)  # a cloud pair: the tile's box support along each DOP direction, in shape 1's frame
    bh = np.empty(3)  # a cloud pair: the half extents of the box GJK measures
    Aabs = np.empty((26, 3))  # a cloud pair: |A^T u_k|, a box's support along u_k is Aabs[k] . half

    def support(side, dx, dy, dz, row):
        """The point of the pair's shape ``side`` (world frame, m) furthest along the world direction d, into
        S[row]. A hull with more than ``SCAN_VERTICES`` vertices is climbed along its edges (coal's adjacency)
        from the previous support vertex: on a convex polytope a vertex no neighbour beats is the furthest."""
        g = gs[side]
        lx = R[side, 0, 0] * dx + R[side, 1, 0] * dy + R[side, 2, 0] * dz  # R^T d: the shape's frame
        ly = R[side, 0, 1] * dx + R[side, 1, 1] * dy + R[side, 2, 1] * dz
        lz = R[side, 0, 2] * dx + R[side, 1, 2] * dy + R[side, 2, 2] * dz
        kind = geom_kind[g]
        if kind == BOX:
            sx = geom_half[g, 0] if lx >= 0.0 else -geom_half[g, 0]
            sy = geom_half[g, 1] if ly >= 0.0 else -geom_half[g, 1]
            sz = geom_half[g, 2] if lz >= 0.0 else -geom_half[g, 2]
        elif kind == CLOUD:  # a cloud tile: its box at T whose half extents ``cloud()`` put in bh
            sx = bh[0] if lx >= 0.0 else -bh[0]
            sy = bh[1] if ly >= 0.0 else -bh[1]
            sz = bh[2] if lz >= 0.0 else -bh[2]
        elif kind == CYLINDER:  # the rim point of the cap facing d (the cap's centre when d is the axis)
            rxy = np.sqrt(lx * lx + ly * ly)
            if rxy > 0.0:
                sx, sy = geom_half[g, 0] * lx / rxy, geom_half[g, 0] * ly / rxy
            else:
                sx, sy = 0.0, 0.0
            sz = geom_half[g, 1] if lz >= 0.0 else -geom_half[g, 1]
        elif kind == SPHERE:
            rn = np.sqrt(lx * lx + ly * ly + lz * lz)
            if rn > 0.0:
                sx, sy, sz = geom_half[g, 0] * lx / rn, geom_half[g, 0] * ly / rn, geom_half[g, 0] * lz / rn
            else:
                sx, sy, sz = geom_half[g, 0], 0.0, 0.0
        else:
            off, cnt = vert_off[g], vert_cnt[g]
            if cnt <= SCAN_VERTICES:
                best = -np.inf
                bi = off
                for i in range(off, off + cnt):
                    s = verts[i, 0] * lx + verts[i, 1] * ly + verts[i, 2] * lz
                    if s > best:
                        best = s
                        bi = i
            else:
                bi = hint[side] if hint[side] >= 0 else off
                best = verts[bi, 0] * lx + verts[bi, 1] * ly + verts[bi, 2] * lz
                moved = True
                while moved:
                    moved = False
                    cur = bi
                    for e in range(nb_off[cur], nb_off[cur + 1]):
                        j = nbrs[e]
                        s = verts[j, 0] * lx + verts[j, 1] * ly + verts[j, 2] * lz
                        if s > best:
                            best = s
                            bi = j
                            moved = True
            hint[side] = bi
            sx, sy, sz = verts[bi, 0], verts[bi, 1], verts[bi, 2]
        for a in range(3):
            S[row, a] = R[side, a, 0] * sx + R[side, a, 1] * sy + R[side, a, 2] * sz + T[side, a]

    def segment(i, j, o):
        """Closest point to the origin on the segment S[i] S[j]: weights into L[o:o + 4]; its squared norm."""
        ab0, ab1, ab2 = S[j, 0] - S[i, 0], S[j, 1] - S[i, 1], S[j, 2] - S[i, 2]
        den = ab0 * ab0 + ab1 * ab1 + ab2 * ab2
        num = -(S[i, 0] * ab0 + S[i, 1] * ab1 + S[i, 2] * ab2)
        for r in range(4):
            L[o + r] = 0.0
        if num <= 0.0 or den <= 0.0:
            L[o + i] = 1.0
            return S[i, 0] * S[i, 0] + S[i, 1] * S[i, 1] + S[i, 2] * S[i, 2]
        if num >= den:
            L[o + j] = 1.0
            return S[j, 0] * S[j, 0] + S[j, 1] * S[j, 1] + S[j, 2] * S[j, 2]
        u = num / den
        L[o + i] = 1.0 - u
        L[o + j] = u
        x0, x1, x2 = S[i, 0] + u * ab0, S[i, 1] + u * ab1, S[i, 2] + u * ab2
        return x0 * x0 + x1 * x1 + x2 * x2

    def triangle(ia, ib, ic, o):
        """Closest point to the origin on the triangle S[ia] S[ib] S[ic] by its Voronoi regions (Ericson
        5.1.5): weights into L[o:o + 4]; its squared norm."""
        a0, a1, a2 = S[ia, 0], S[ia, 1], S[ia, 2]
        b0, b1, b2 = S[ib, 0], S[ib, 1], S[ib, 2]
        c0, c1, c2 = S[ic, 0], S[ic, 1], S[ic, 2]
        ab0, ab1, ab2 = b0 - a0, b1 - a1, b2 - a2
        ac0, ac1, ac2 = c0 - a0, c1 - a1, c2 - a2
        d1 = -(ab0 * a0 + ab1 * a1 + ab2 * a2)
        d2 = -(ac0 * a0 + ac1 * a1 + ac2 * a2)
        d3 = -(ab0 * b0 + ab1 * b1 + ab2 * b2)
        d4 = -(ac0 * b0 + ac1 * b1 + ac2 * b2)
        d5 = -(ab0 * c0 + ab1 * c1 + ab2 * c2)
        d6 = -(ac0 * c0 + ac1 * c1 + ac2 * c2)
        va = d3 * d6 - d5 * d4
        vb = d5 * d2 - d1 * d6
        vc = d1 * d4 - d3 * d2
        # the region of the origin: a vertex (u = v), an edge (u, v) or the face (u = -1)
        u, v = -1, -1
        if d1 <= 0.0 and d2 <= 0.0:
            u, v = ia, ia
        elif d3 >= 0.0 and d4 <= d3:
            u, v = ib, ib
        elif vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
            u, v = ia, ib
        elif d6 >= 0.0 and d5 <= d6:
            u, v = ic, ic
        elif vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
            u, v = ia, ic
        elif va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
            u, v = ib, ic
        elif not va + vb + vc > 0.0:  # a flat triangle (rounding): its edge closest to the origin
            u, v = ia, ib
            best = segment(ia, ib, o)
            s = segment(ia, ic, o)
            if s < best:
                best, u, v = s, ia, ic
            s = segment(ib, ic, o)
            if s < best:
                u, v = ib, ic
        if u >= 0:
            return segment(u, v, o)  # a vertex is the segment from it to itself
        den = va + vb + vc
        for r in range(4):
            L[o + r] = 0.0
        wb = vb / den
        wc = vc / den
        L[o + ia] = 1.0 - wb - wc
        L[o + ib] = wb
        L[o + ic] = wc
        x0 = a0 + wb * ab0 + wc * ac0
        x1 = a1 + wb * ab1 + wc * ac1
        x2 = a2 + wb * ab2 + wc * ac2
        return x0 * x0 + x1 * x1 + x2 * x2

    def closest(n):
        """Closest point to the origin on the simplex S[:n] (n = 2..4): weights into L[4:8]; its squared norm,
        or -1 when the origin is inside the tetrahedron (the shapes intersect)."""
        if n == 2:
            return segment(0, 1, 4)
        if n == 3:
            return triangle(0, 1, 2, 4)
        best = np.inf
        for f in range(4):  # the faces (0 1 2 | 3), (0 2 3 | 1), (0 3 1 | 2), (1 3 2 | 0)
            ia = 0 if f < 3 else 1
            ib = (1, 2, 3, 3)[f]
            ic = (2, 3, 1, 2)[f]
            io = (3, 1, 2, 0)[f]
            ab0, ab1, ab2 = S[ib, 0] - S[ia, 0], S[ib, 1] - S[ia, 1], S[ib, 2] - S[ia, 2]
            ac0, ac1, ac2 = S[ic, 0] - S[ia, 0], S[ic, 1] - S[ia, 1], S[ic, 2] - S[ia, 2]
            n0 = ab1 * ac2 - ab2 * ac1
            n1 = ab2 * ac0 - ab0 * ac2
            n2 = ab0 * ac1 - ab1 * ac0
            sp = -(S[ia, 0] * n0 + S[ia, 1] * n1 + S[ia, 2] * n2)
            sd = (S[io, 0] - S[ia, 0]) * n0 + (S[io, 1] - S[ia, 1]) * n1 + (S[io, 2] - S[ia, 2]) * n2
            # the origin beyond this face (or the tetrahedron flat there: test the face anyway)
            if sp * sd < 0.0 or sd * sd <= (n0 * n0 + n1 * n1 + n2 * n2) * 1e-24:
                s = triangle(ia, ib, ic, 8)
                if s < best:
                    best = s
                    for r in range(4):
                        L[4 + r] = L[8 + r]
        return -1.0 if best == np.inf else best

    def gjk(d_lim, vx, vy, vz):
        """GJK on A - B for the shapes placed in R, T, from the difference of their origins: (status, the
        simplex's size n, |v|^2, hit). OK: the distance is sqrt(|v|^2), the witnesses in S[4:8], S[8:12]
        weighted by L[:n]; BEYOND: not closer than ``d_lim``; FALLBACK: coal's (``hit``: certified in
        contact). The start direction is (vx, vy, vz), a point of A - B's neighbourhood."""
        if vx * vx + vy * vy + vz * vz < 1e-24:
            vx, vy, vz = 1.0, 0.0, 0.0
        n = 0
        status = FALLBACK
        vv = 0.0
        v_norm = 0.0
        vw = 0.0
        hit = False
        for _ in range(MAX_ITERATIONS + 1):
            support(0, -vx, -vy, -vz, 4 + n)
            support(1, vx, vy, vz, 8 + n)
            wx, wy, wz = S[4 + n, 0] - S[8 + n, 0], S[4 + n, 1] - S[8 + n, 1], S[4 + n, 2] - S[8 + n, 2]
            vw = vx * wx + vy * wy + vz * wz
            # v.w / |v| bounds the distance from below for any direction v (w is A - B's support point in
            # -v): at or above d_lim the pair is not kept, whatever its distance (the early exit of a pair the
            # broad phase let through, and all a collision test with a small d_i needs)
            v_norm = np.sqrt(vv) if n > 0 else np.sqrt(vx * vx + vy * vy + vz * vz)
            if vw >= d_lim * v_norm and vw > CONTACT_M * v_norm:
                status = BEYOND
                break
            if n > 0:
                if vv - vw <= REL_TOLERANCE * vv + ABS_TOLERANCE_M * v_norm:
                    if vw > CONTACT_M * v_norm:  # certified separated by more than CONTACT_M
                        status = OK  # the support point is no closer: v is the closest point of A - B
                    break
            S[n, 0], S[n, 1], S[n, 2] = wx, wy, wz
            n += 1
            if n == 1:
                s = wx * wx + wy * wy + wz * wz
                L[4] = 1.0
            else:
                s = closest(n)
                if s < 0.0:
                    hit = True
                    break  # the origin inside: penetration
                if s >= vv * (1.0 - 1e-14):  # no progress (rounding): the previous simplex and weights are the
                    n -= 1  # answer, if the gap at the last support point is small and the pair certified apart
                    if vv - vw <= NO_PROGRESS_REL * vv + ABS_TOLERANCE_M * v_norm and vw > CONTACT_M * v_norm:
                        status = OK
                    break
            m = 0  # keep the points with a positive weight, in order
            for i in range(n):
                if L[4 + i] > 0.0:
                    if m != i:
                        for a in range(3):
                            S[m, a] = S[i, a]
                            S[4 + m, a] = S[4 + i, a]
                            S[8 + m, a] = S[8 + i, a]
                    L[m] = L[4 + i]
                    m += 1
            n = m
            vx = vy = vz = 0.0
            for i in range(n):
                vx += L[i] * S[i, 0]
                vy += L[i] * S[i, 1]
                vz += L[i] * S[i, 2]
            vv = vx * vx + vy * vy + vz * vz
            if vv < CONTACT_M2:
                hit = True
                break  # contact: coal decides
        return status, n, vv, hit

    def witness(n, d, row):
        """The robot-side witness point and the unit normal of GJK's answer into W[row]."""
        for a in range(3):
            s1 = 0.0
            s2 = 0.0
            for i in range(n):
                s1 += L[i] * S[4 + i, a]
                s2 += L[i] * S[8 + i, a]
            W[row, a] = s1
            W[row, 3 + a] = (s2 - s1) / d

    def dop_bound(g, px, py, pz, use_slack, slack, radius, limit):
        """A lower bound (m) of the distance from geometry g (side 1) to a body about the tile-frame point p that
        lies within ``radius`` of p and within ``slack[k]`` of it along each direction u_k (a ball: slack 0;
        a cube or box: its supports and circumscribed radius): first the distance from p, in g's frame, to g's
        box (the DOP's axis entries) less the radius, and when that is below ``limit``, the 26-DOP's max over u
        of u . x - h(u) - slack, when the slack is given, else less the radius."""
        x0 = A[0, 0] * px + A[0, 1] * py + A[0, 2] * pz + bt[0]
        x1 = A[1, 0] * px + A[1, 1] * py + A[1, 2] * pz + bt[1]
        x2 = A[2, 0] * px + A[2, 1] * py + A[2, 2] * pz + bt[2]
        o0 = max(x0 - dop[g, 21], -dop[g, 4] - x0, 0.0)
        o1 = max(x1 - dop[g, 15], -dop[g, 10] - x1, 0.0)
        o2 = max(x2 - dop[g, 13], -dop[g, 12] - x2, 0.0)
        lb = np.sqrt(o0 * o0 + o1 * o1 + o2 * o2) - radius
        if lb >= limit:
            return lb
        for k in range(26):
            s = DOP[k, 0] * x0 + DOP[k, 1] * x1 + DOP[k, 2] * x2 - dop[g, k] - (slack[k] if use_slack else radius)
            if s > lb:
                lb = s
        return lb

    def cloud(d_lim):
        """The distance from shape 1 to the nearest box of the cloud tile gs[1] (placed in R[1], T[1]): its
        blocks nearest-bound first, GJK on each box whose bound is below the best distance so far. The bounds
        are shape 1's 26-DOP (``dop``) against a block's bounding sphere or against the box itself (its support
        along u, |A^T u| . half), and once a box is found, the plane through its witness. (status, d, hit); OK
        leaves the witness in W[1]."""
        g1, g2 = gs[0], gs[1]
        # A = R1^T R2, bt = R1^T (T2 - T1): a point of the tile's frame in shape 1's frame
        for i in range(3):
            for j in range(3):
                A[i, j] = R[0, 0, i] * R[1, 0, j] + R[0, 1, i] * R[1, 1, j] + R[0, 2, i] * R[1, 2, j]
            bt[i] = (R[0, 0, i] * (T[1, 0] - T[0, 0]) + R[0, 1, i] * (T[1, 1] - T[0, 1])
                     + R[0, 2, i] * (T[1, 2] - T[0, 2]))
        for k in range(26):
            for j in range(3):
                Aabs[k, j] = abs(A[0, j] * DOP[k, 0] + A[1, j] * DOP[k, 1] + A[2, j] * DOP[k, 2])
            tile[k] = Aabs[k, 0] * dop[g2, 0] + Aabs[k, 1] * dop[g2, 1] + Aabs[k, 2] * dop[g2, 2]
        tile_r = np.sqrt(dop[g2, 0] ** 2 + dop[g2, 1] ** 2 + dop[g2, 2] ** 2)
        if dop_bound(g1, 0.0, 0.0, 0.0, True, tile, tile_r, d_lim) >= d_lim:  # the tile's box (its dop row)
            return BEYOND, d_lim, False
        # shape 1's DOP centre in the world: GJK starts from it towards each box
        l0 = 0.5 * (dop[g1, 21] - dop[g1, 4])
        l1 = 0.5 * (dop[g1, 15] - dop[g1, 10])
        l2 = 0.5 * (dop[g1, 13] - dop[g1, 12])
        C0 = R[0, 0, 0] * l0 + R[0, 0, 1] * l1 + R[0, 0, 2] * l2 + T[0, 0]
        C1 = R[0, 1, 0] * l0 + R[0, 1, 1] * l1 + R[0, 1, 2] * l2 + T[0, 1]
        C2 = R[0, 2, 0] * l0 + R[0, 2, 1] * l1 + R[0, 2, 2] * l2 + T[0, 2]
        T20, T21, T22 = T[1, 0], T[1, 1], T[1, 2]
        b0, b1 = vert_off[g2], vert_off[g2] + vert_cnt[g2]
        blb = np.empty(b1 - b0)
        for b in range(b0, b1):
            blb[b - b0] = dop_bound(g1, block[b, 0], block[b, 1], block[b, 2], False, cube, block[b, 3], d_lim)
        best = d_lim
        found = False
        # Once a box is found at distance best along the unit normal n from shape 1's witness p1, the plane
        # through p1 normal to n supports shape 1, so n . c - n . p1 - (a box's support along n) bounds any
        # other box's distance: nt = R2^T n in the tile frame and the constant n . (T2 - p1)
        nt0 = nt1 = nt2 = 0.0
        base = -np.inf
        for i in np.argsort(blb):
            if blb[i] >= best:
                break
            b = b0 + i
            if found and nt0 * block[b, 0] + nt1 * block[b, 1] + nt2 * block[b, 2] + base - block[b, 3] >= best:
                continue
            for v in range(block_start[b], block_start[b + 1]):
                hx, hy, hz = box[v, 3], box[v, 4], box[v, 5]
                if found and (nt0 * box[v, 0] + nt1 * box[v, 1] + nt2 * box[v, 2] + base
                              - abs(nt0) * hx - abs(nt1) * hy - abs(nt2) * hz) >= best:
                    continue
                for k in range(26):
                    cube[k] = Aabs[k, 0] * hx + Aabs[k, 1] * hy + Aabs[k, 2] * hz
                if dop_bound(g1, box[v, 0], box[v, 1], box[v, 2], True, cube,
                             np.sqrt(hx * hx + hy * hy + hz * hz), best) >= best:
                    continue
                bh[0], bh[1], bh[2] = hx, hy, hz
                T[1, 0] = R[1, 0, 0] * box[v, 0] + R[1, 0, 1] * box[v, 1] + R[1, 0, 2] * box[v, 2] + T20
                T[1, 1] = R[1, 1, 0] * box[v, 0] + R[1, 1, 1] * box[v, 1] + R[1, 1, 2] * box[v, 2] + T21
                T[1, 2] = R[1, 2, 0] * box[v, 0] + R[1, 2, 1] * box[v, 1] + R[1, 2, 2] * box[v, 2] + T22
                status, n, vv, hit = gjk(best, C0 - T[1, 0], C1 - T[1, 1], C2 - T[1, 2])
                if status == FALLBACK:
                    T[1, 0], T[1, 1], T[1, 2] = T20, T21, T22
                    return FALLBACK, 0.0, hit
                if status == OK:
                    d = np.sqrt(vv)
                    if d < best:
                        best = d
                        found = True
                        witness(n, d, 1)
                        nx, ny, nz = W[1, 3], W[1, 4], W[1, 5]
                        nt0 = R[1, 0, 0] * nx + R[1, 1, 0] * ny + R[1, 2, 0] * nz
                        nt1 = R[1, 0, 1] * nx + R[1, 1, 1] * ny + R[1, 2, 1] * nz
                        nt2 = R[1, 0, 2] * nx + R[1, 1, 2] * ny + R[1, 2, 2] * nz
                        base = nx * (T20 - W[1, 0]) + ny * (T21 - W[1, 1]) + nz * (T22 - W[1, 2])
        T[1, 0], T[1, 1], T[1, 2] = T20, T21, T22
        return (OK if found else BEYOND), best, False

    nk = 0
    nl = 0
    for c in range(N):
        k = cand[c]
        gs[0], gs[1] = pair_g1[k], pair_g2[k]
        if geom_kind[gs[0]] == OTHER or geom_kind[gs[1]] == OTHER or geom_kind[gs[0]] == CLOUD:
            left[nl] = k
            nl += 1
            continue
        for side in range(2):  # R, T = H[joint] @ M: the joint's world placement times the geometry's in it
            g = gs[side]
            j = geom_joint[g]
            for r in range(3):
                for q in range(3):
                    R[side, r, q] = H[j, r, 0] * geom_M[g, 0, q] + H[j, r, 1] * geom_M[g, 1, q] + H[j, r, 2] * geom_M[g, 2, q]
                T[side, r] = H[j, r, 0] * geom_M[g, 0, 3] + H[j, r, 1] * geom_M[g, 1, 3] + H[j, r, 2] * geom_M[g, 2, 3] + H[j, r, 3]
            hint[side] = -1

        if geom_kind[gs[1]] == CLOUD:
            status, d, hit = cloud(d_i)
        else:
            status, n, vv, hit = gjk(d_i, T[0, 0] - T[1, 0], T[0, 1] - T[1, 1], T[0, 2] - T[1, 2])
            d = np.sqrt(vv)
            if status == OK and d < d_i:
                witness(n, d, 1)
        if status == BEYOND:
            continue
        if status != OK:
            left[nl] = k
            left_hit[nl] = hit
            nl += 1
            if hit and first_contact:
                break
            continue
        if d < d_i:
            keep[nk] = k
            dist[nk] = d
            for a in range(3):
                p1[nk, a] = W[1, a]
                normal[nk, a] = W[1, 3 + a]
            nk += 1
    return keep[:nk], dist[:nk], p1[:nk], normal[:nk], left[:nl], left_hit[:nl]


@njit(_SIG_CANDIDATES, cache=True)
def candidates_distances(H, cand, pair_g1, pair_g2, geom_joint, geom_M, geom_kind, geom_half, verts, nb_off, nbrs,
                         vert_off, vert_cnt, dop, box, block, block_start, d_i):
    """Over the broad phase's candidate pairs ``cand``: (kept pair indices, distances m, robot-side witness
    points, unit normals from side 1 to side 2) of the pairs closer than ``d_i``, and the pairs left to coal
    (another shape, contact, penetration, no convergence), each list in the order of ``cand``."""
    keep, dist, p1, normal, left, _ = pair_distances(H, cand, pair_g1, pair_g2, geom_joint, geom_M, geom_kind,
                                                     geom_half, verts, nb_off, nbrs, vert_off, vert_cnt, dop,
                                                     box, block, block_start, d_i, False)
    return keep, dist, p1, normal, left
