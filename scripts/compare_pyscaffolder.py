#!/usr/bin/env python3
"""Side by side: `porospline generate` on balljoint.tdf against PyScaffolder's
generate_scaffold on a grid of the same size, in one run.

PyScaffolder fills an input surface with a TPMS on a regular grid of its bounding box; it gets
the balljoint's outer surface (porospline's solid with the threshold below every psi) and a
Schwarz P of the same period count along the longest side. Needs: pip install PyScaffolder
trimesh numpy.  Run from the repository root:
    python3 scripts/compare_pyscaffolder.py [../shared/data/balljoint.tdf] [100 200]
"""
import json, os, subprocess, sys, tempfile, time
import numpy as np
import trimesh
import PyScaffolder

src = sys.argv[1] if len(sys.argv) > 1 else "../shared/data/balljoint.tdf"
sizes = [int(x) for x in sys.argv[2:]] or [100, 200]
tmp = tempfile.mkdtemp()
subprocess.run(["cargo", "build", "--release", "-q"], check=True)
exe = os.path.abspath("target/release/porospline")
shell = os.path.join(tmp, "shell.obj")
# The outer surface: a threshold below every psi fills the solid (40 samples: at least 2 per cell).
subprocess.run([exe, "generate", "-q", "--from", src, "--threshold=-10", "--resolution", "40", "--out", shell], check=True)
m = trimesh.load(shell, process=False)
v = np.asarray(m.vertices, dtype=np.float64)
f = np.asarray(m.faces, dtype=np.int32)

for n in sizes:
    rep = os.path.join(tmp, f"r{n}.json")
    t = time.perf_counter()
    subprocess.run([exe, "generate", "-q", "--from", src, "--resolution", str(n), "--out", os.path.join(tmp, f"s{n}.stl"), "--report", rep], check=True)
    ours_cli = time.perf_counter() - t
    r = json.load(open(rep))
    # The whole command without the thickness measure (--voxel 0), which at fine grids of the
    # balljoint refines to 16 million voxels and can take as long as the rest.
    t = time.perf_counter()
    subprocess.run([exe, "generate", "-q", "--from", src, "--resolution", str(n), "--voxel", "0", "--out", os.path.join(tmp, f"s{n}.stl")], check=True)
    ours_no_measure = time.perf_counter() - t
    p = PyScaffolder.Parameter()
    p.surface_name = "schwarzp"
    p.grid_size = n
    p.isolevel = 0.0
    p.coff = np.pi * 2 * 16 / (v.max(0) - v.min(0)).max()
    t = time.perf_counter()
    out = PyScaffolder.generate_scaffold(v, f, p)
    theirs = time.perf_counter() - t
    # The same job as PyScaffolder's: infill of the same shell (generate --mesh), the same P,
    # 16 cells along the longest side, the same grid (n nodes along each side of the box,
    # as PyScaffolder's grid_size).
    lo, hi = v.min(0), v.max(0)
    res = str(n)
    t = time.perf_counter()
    subprocess.run([exe, "generate", "-q", "--mesh", shell, "--tpms", "p", "--threshold", "0",
                    "--cell-size", str((hi - lo).max() / 16), "--resolution", res, "--voxel", "0",
                    "--out", os.path.join(tmp, f"i{n}.stl"), "--report", rep], check=True)
    infill = time.perf_counter() - t
    ri = json.load(open(rep))
    print(f"grid {n}: porospline generate --mesh (infill, the same job) {infill:.3f} s whole command, "
          f"{ri['triangles']} triangles, grid {ri['resolution']}; PyScaffolder {theirs / infill:.1f}x slower")
    # (No figure "without writing": the meshes are written beside the thickness measure.)
    print(f"grid {n}: porospline generate {ours_cli:.3f} s whole command with "
          f"{r['bytes']['mesh'] / 1e6:.0f} MB STL, {r['triangles']} triangles; "
          f"PyScaffolder {theirs:.3f} s, {len(out.f)} faces; ratio {theirs / ours_cli:.1f}x whole command; "
          f"{ours_no_measure:.3f} s and {theirs / ours_no_measure:.1f}x without the thickness measure")
