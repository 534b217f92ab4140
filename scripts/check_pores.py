#!/usr/bin/env python3
"""A filled part's pore and wall sizes by an independent route, beside the report's.

    python3 scripts/check_pores.py OUT.stl PART.stl REPORT.json VOXEL_MM

The output mesh and the part are voxelized here (numpy ray parity along z through voxel
centres, a hair off them; a column with an odd number of crossings, a ray through an edge,
is left empty and counted), and porespy's `local_thickness` (method 'dt') is taken of the void inside the part
and of the solid, as diameters in mm. Prints both beside the report's `thickness`. Needs numpy,
trimesh and porespy (pip). Not part of `cargo test`.
"""
import sys, json, numpy as np, trimesh, porespy as ps
out, part, rep, h = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
r = json.load(open(rep))
m = trimesh.load(out); p = trimesh.load(part)
lo, hi = p.bounds
lo = lo - 2 * h; hi = hi + 2 * h
n = np.ceil((hi - lo) / h).astype(int)
# The rays pass a hair off the voxel centres, so that none runs through a mesh's edge or
# vertex on a grid (a box's faces, a grid-made scaffold's vertices).
JX, JY = 1.234567e-4, 2.345678e-4
def voxelize(mesh):
    T = mesh.vertices[mesh.faces]  # (t,3,3)
    a, b, c = T[:, 0], T[:, 1], T[:, 2]
    # columns (i,j) with centre lo + (i+0.5)h
    ci = (T[:, :, 0] - lo[0]) / h - 0.5 - JX
    cj = (T[:, :, 1] - lo[1]) / h - 0.5 - JY
    i0 = np.ceil(ci.min(1)).astype(int); i1 = np.floor(ci.max(1)).astype(int)
    j0 = np.ceil(cj.min(1)).astype(int); j1 = np.floor(cj.max(1)).astype(int)
    hits_i, hits_j, hits_z = [], [], []
    span = max((i1 - i0).max(), (j1 - j0).max()) + 1
    for di in range(span):
        for dj in range(span):
            i = i0 + di; j = j0 + dj
            ok = (i <= i1) & (j <= j1)
            if not ok.any():
                continue
            x = lo[0] + (i[ok] + 0.5 + JX) * h; y = lo[1] + (j[ok] + 0.5 + JY) * h
            A, B, C = a[ok], b[ok], c[ok]
            # barycentric in xy
            d = (B[:, 0] - A[:, 0]) * (C[:, 1] - A[:, 1]) - (C[:, 0] - A[:, 0]) * (B[:, 1] - A[:, 1])
            good = np.abs(d) > 1e-300
            l1 = ((B[:, 0] - x) * (C[:, 1] - y) - (C[:, 0] - x) * (B[:, 1] - y)) / np.where(good, d, 1)
            l2 = ((C[:, 0] - x) * (A[:, 1] - y) - (A[:, 0] - x) * (C[:, 1] - y)) / np.where(good, d, 1)
            l3 = 1 - l1 - l2
            # half-open rule against double counting on shared edges
            inside = good & (l1 > 0) & (l2 > 0) & (l3 > 0)
            z = l1 * A[:, 2] + l2 * B[:, 2] + l3 * C[:, 2]
            hits_i.append(i[ok][inside]); hits_j.append(j[ok][inside]); hits_z.append(z[inside])
    hi_, hj, hz = map(np.concatenate, (hits_i, hits_j, hits_z))
    vol = np.zeros(n, bool)
    order = np.lexsort((hz, hj, hi_))
    hi_, hj, hz = hi_[order], hj[order], hz[order]
    key = hi_ * n[1] + hj
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    ends = np.r_[starts[1:], len(key)]
    zc = lo[2] + (np.arange(n[2]) + 0.5) * h
    odd = 0
    for s, e in zip(starts, ends):
        zs = hz[s:e]
        if len(zs) % 2:
            odd += 1
            continue
        cnt = np.searchsorted(zs, zc)
        vol[hi_[s], hj[s]] = cnt % 2 == 1
    return vol, odd
ip, o1 = voxelize(p)
isol, o2 = voxelize(m)
void = ip & ~isol
print("odd columns", o1, o2)
print("porosity voxels %.4f report %.4f" % (1 - (isol & ip).sum() / ip.sum(), r["porosity"]))
lt = ps.filters.local_thickness(void, method='dt')
v = lt[void] * 2 * h
print("porespy pore diameter median %.3f p10 %.3f p90 %.3f mm" % tuple(np.percentile(v, [50, 10, 90])))
lw = ps.filters.local_thickness(isol, method='dt')
w = lw[isol] * 2 * h
print("porespy wall median %.3f p10 %.3f p90 %.3f" % tuple(np.percentile(w, [50, 10, 90])))
t = r["thickness"]
print("report pore", {k: round(t["pore_mm"][k], 3) for k in ("median", "p10", "p90")}, "wall", {k: round(t["wall_mm"][k], 3) for k in ("median", "p10", "p90")})
