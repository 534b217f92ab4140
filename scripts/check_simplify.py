#!/usr/bin/env python3
"""Checks a simplified mesh against the unsimplified one with independent tools (trimesh,
manifold3d, scipy): closed, winding-consistent, outward, manifold, the volume change, and the
distance both ways (sampled points of each surface to the other; with pymeshlab installed,
also its Hausdorff distance from 2 M points of the simplified surface).

usage: scripts/check_simplify.py WHOLE.stl SIMPLIFIED.stl TOL_MM [SAMPLES]

needs: pip install numpy trimesh manifold3d scipy rtree (trimesh's closest points use scipy
and rtree, and fail without them).
"""
import sys

import numpy as np
import trimesh
import manifold3d


def load(path):
    m = trimesh.load(path, process=False)
    m.merge_vertices()
    return m


def distances(points, mesh):
    _, d, _ = trimesh.proximity.closest_point(mesh, points)
    return d


def main():
    whole, simp, tol = load(sys.argv[1]), load(sys.argv[2]), float(sys.argv[3])
    n = int(sys.argv[4]) if len(sys.argv) > 4 else 20000
    for name, m in [("whole", whole), ("simplified", simp)]:
        mm = manifold3d.Manifold(
            manifold3d.Mesh(
                vert_properties=np.asarray(m.vertices, dtype=np.float32),
                tri_verts=np.asarray(m.faces, dtype=np.uint32),
            )
        )
        print(
            f"{name}: {len(m.faces)} triangles, watertight {m.is_watertight}, "
            f"winding {m.is_winding_consistent}, volume {m.volume:.9e}, "
            f"euler {m.euler_number}, manifold3d {mm.status()}"
        )
    print(f"triangle ratio {len(simp.faces) / len(whole.faces):.4f}")
    print(f"volume change {(simp.volume - whole.volume) / whole.volume:+.5%}")
    rng = np.random.default_rng(1)
    a = whole.vertices[rng.choice(len(whole.vertices), min(n, len(whole.vertices)), replace=False)]
    b, _ = trimesh.sample.sample_surface(simp, n, seed=2)
    d1, d2 = distances(a, simp), distances(b, whole)
    print(f"whole vertices -> simplified: max {d1.max():.6g}, mean {d1.mean():.6g} ({d1.max() / tol:.3f} tol)")
    print(f"simplified surface -> whole: max {d2.max():.6g}, mean {d2.mean():.6g} ({d2.max() / tol:.3f} tol)")
    try:
        import pymeshlab
    except ImportError:
        return
    # Denser, the way back: pymeshlab's Hausdorff distance from 2 M points of the simplified
    # surface (faces and edges) to the whole mesh.
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(sys.argv[2])
    ms.load_new_mesh(sys.argv[1])
    r = ms.get_hausdorff_distance(sampledmesh=0, targetmesh=1, samplevert=False, sampleedge=True,
                                  sampleface=True, samplenum=2000000, savesample=True)
    # Mesh 2 holds the closest points, mesh 3 the samples.
    d = np.linalg.norm(ms.mesh(2).vertex_matrix() - ms.mesh(3).vertex_matrix(), axis=1)
    print(f"dense simplified surface -> whole (pymeshlab, {r['n_samples']} points): max {r['max']:.6g} "
          f"({r['max'] / tol:.3f} tol), {(d > tol).sum()} past 1 tol")


if __name__ == "__main__":
    main()
