#!/usr/bin/env python3
"""Independent checks of porospline meshes with trimesh and manifold3d.

    python3 scripts/verify_meshes.py FILE.stl|ply|obj [...]
For each file: watertight, winding consistent, volume sign, Euler number, degenerate faces,
merged-duplicate count (trimesh), and whether manifold3d accepts it as a manifold.
"""
import sys
import numpy as np
import trimesh
import manifold3d

for path in sys.argv[1:]:
    m = trimesh.load(path, process=False, force="mesh")
    if path.lower().endswith(".stl"):
        # STL stores a triangle soup: merge identical coordinates, as every reader does.
        m.merge_vertices(merge_tex=True, merge_norm=True, digits_vertex=None)
    nv = len(m.vertices)
    merged = m.copy()
    merged.merge_vertices()
    area = m.area_faces
    print(f"{path}: {len(m.faces)} faces, {nv} vertices ({nv - len(merged.vertices)} more merged at trimesh's tolerance)")
    print(f"  trimesh: watertight {m.is_watertight}, winding consistent {m.is_winding_consistent}, "
          f"volume {m.volume:.6e}, euler {m.euler_number}, zero-area faces {(area <= 0).sum()}, "
          f"min area {area.min():.3e}, bodies {len(m.split(only_watertight=False))}")
    try:
        mm = manifold3d.Mesh(vert_properties=np.asarray(m.vertices, dtype=np.float32),
                             tri_verts=np.asarray(m.faces, dtype=np.uint32))
        man = manifold3d.Manifold(mm)
        print(f"  manifold3d: status {man.status()}, volume {man.volume():.6e}, genus {man.genus()}")
    except Exception as e:  # noqa: BLE001
        print(f"  manifold3d: failed: {e}")
