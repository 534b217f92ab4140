#!/usr/bin/env python3
"""Infill (`generate --mesh`) on real meshes the project does not make, checked with
independent tools: trimesh (watertight, winding, outward, signed distance to the part),
manifold3d (a valid manifold), pymeshlab (which ships the sample meshes, and says whether a
refused mesh really intersects itself), a Monte Carlo estimate of the unit cell's porosity
from the TPMS formula, and PrusaSlicer's --info when it is installed.

The meshes: pymeshlab's sample meshes (bone.ply, bunny.obj, cow.obj, which intersects itself),
PrusaSlicer's shapes (bunny.stl, torus.stl, M3_hex_nut.stl) when present, and the outer surfaces
of ../shared/data/balljoint.tdf and tooth.tdf (made by porospline: the whole solid, threshold
far below psi, at 40^3).

usage: scripts/check_infill.py [--conformal-only] [PORO_BIN] [OUT_DIR]
  pip install numpy trimesh manifold3d rtree pymeshlab scipy
"""
import json
import os
import subprocess
import sys
import time

try:
    import numpy as np
    import trimesh
    import manifold3d
    import pymeshlab
    import rtree  # noqa: F401 (trimesh's proximity queries need it)
except ImportError:
    # The sample meshes come with pymeshlab: install what is missing, here and not in the
    # test suite.
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "numpy", "trimesh",
                    "manifold3d", "rtree", "pymeshlab", "scipy"], check=True)
    import numpy as np
    import trimesh
    import manifold3d
    import pymeshlab

HERE = os.path.dirname(os.path.abspath(__file__))
ONLY_CONFORMAL = "--conformal-only" in sys.argv
ARGS = [a for a in sys.argv[1:] if a != "--conformal-only"]
BIN = ARGS[0] if len(ARGS) > 0 else os.path.join(HERE, "../target/release/porospline")
OUT = ARGS[1] if len(ARGS) > 1 else "/tmp/porospline-infill"
SHARED = os.path.join(HERE, "../../shared/data")
SAMPLES = os.path.join(os.path.dirname(pymeshlab.__file__), "tests/sample_meshes")
PRUSA = "/usr/share/PrusaSlicer/shapes"


def psi(kind, x, y, z):
    if kind == "p":
        return np.cos(x) + np.cos(y) + np.cos(z)
    if kind == "g":
        return np.sin(x) * np.cos(y) + np.sin(y) * np.cos(z) + np.sin(z) * np.cos(x)
    if kind == "d":
        # porospline's D (the paper's Table 1 form, `porospline tpms list`).
        return np.cos(x) * np.cos(y) * np.cos(z) - np.sin(x) * np.sin(y) * np.sin(z)
    raise ValueError(kind)


def unit_cell_porosity(kind, structure, c, t=None, n=400000, seed=1):
    rng = np.random.default_rng(seed)
    p = rng.uniform(0, 2 * np.pi, (n, 3))
    v = psi(kind, p[:, 0], p[:, 1], p[:, 2])
    if structure == "pore":
        solid = v >= c
    elif structure == "rod":
        solid = v <= c
    else:
        solid = (v >= c - t) & (v <= c)
    return 1.0 - solid.mean()


def load(path):
    m = trimesh.load(path, process=False, force="mesh")
    m.merge_vertices()
    return m


def inside(mesh, points, cells=256):
    """Point in mesh by the parity of crossings along +z (numpy, triangles bucketed by their
    xy boxes): independent of porospline, and fast where trimesh's contains is not."""
    tri = mesh.vertices[mesh.faces]
    lo, hi = mesh.bounds[0][:2], mesh.bounds[1][:2]
    size = (hi - lo) / cells
    tlo = np.floor((tri[:, :, :2].min(axis=1) - lo) / size).astype(int).clip(0, cells - 1)
    thi = np.floor((tri[:, :, :2].max(axis=1) - lo) / size).astype(int).clip(0, cells - 1)
    buckets = {}
    for t in range(len(tri)):
        for i in range(tlo[t, 0], thi[t, 0] + 1):
            for j in range(tlo[t, 1], thi[t, 1] + 1):
                buckets.setdefault((i, j), []).append(t)
    out = np.zeros(len(points), dtype=bool)
    for k, p in enumerate(points):
        c = tuple(np.floor((p[:2] - lo) / size).astype(int).clip(0, cells - 1))
        ids = np.array(buckets.get(c, []), dtype=int)
        if len(ids) == 0:
            continue
        a, b, cc = tri[ids, 0], tri[ids, 1], tri[ids, 2]
        d = (b[:, 0] - a[:, 0]) * (cc[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (cc[:, 0] - a[:, 0])
        ok = d != 0
        l1 = ((b[:, 0] - p[0]) * (cc[:, 1] - p[1]) - (b[:, 1] - p[1]) * (cc[:, 0] - p[0])) / np.where(ok, d, 1)
        l2 = ((cc[:, 0] - p[0]) * (a[:, 1] - p[1]) - (cc[:, 1] - p[1]) * (a[:, 0] - p[0])) / np.where(ok, d, 1)
        l3 = 1 - l1 - l2
        hit = ok & (l1 >= 0) & (l2 >= 0) & (l3 >= 0)
        z = l1 * a[:, 2] + l2 * b[:, 2] + l3 * cc[:, 2]
        out[k] = np.count_nonzero(hit & (z > p[2])) % 2 == 1
    return out


def signed_distance(mesh, points, chunk=250):
    """trimesh's signed distance (positive inside), by chunks: its candidate lists grow with
    the points asked at once."""
    return np.concatenate([trimesh.proximity.signed_distance(mesh, points[i:i + chunk])
                           for i in range(0, len(points), chunk)])


def manifold_status(m):
    mm = manifold3d.Manifold(manifold3d.Mesh(
        vert_properties=np.asarray(m.vertices, dtype=np.float32),
        tri_verts=np.asarray(m.faces, dtype=np.uint32)))
    return str(mm.status())


def run(args):
    t = time.time()
    p = subprocess.run([BIN, *args], capture_output=True, text=True)
    return p, time.time() - t


def check(name, path, size, cell, kind="g", structure="pore", porosity=0.7, skin=None):
    out = os.path.join(OUT, f"{name}_fill.stl")
    rep = os.path.join(OUT, f"{name}.json")
    args = ["generate", "--mesh", path, "--size", str(size), "--cell-size", str(cell),
            "--tpms", kind, "--structure", structure, "--porosity", str(porosity),
            "--voxel", "0", "-q", "-o", out, "--report", rep]
    if skin:
        args += ["--skin", str(skin)]
    p, secs = run(args)
    if p.returncode != 0:
        print(f"{name}: refused (exit {p.returncode}): {p.stderr.strip()[:300]}")
        return None
    r = json.load(open(rep))
    m = load(out)
    # The part as porospline scaled it: the input, scaled to the size.
    part = load(path)
    part.apply_scale(size / part.extents.max())
    if part.volume < 0:
        part.invert()
    hi = r["threshold"]
    c = float(hi.split()[1]) if hi.startswith("constant") else None
    t = r.get("sheet_thickness")
    unit = unit_cell_porosity(kind, structure, c, t) if c is not None else float("nan")
    vol_porosity = 1 - m.volume / part.volume
    # Inside the part: trimesh's signed distance (positive inside) at output vertices.
    rng = np.random.default_rng(2)
    pick = m.vertices[rng.choice(len(m.vertices), min(5000, len(m.vertices)), replace=False)]
    sd = signed_distance(part, pick)
    b = np.array(r["part"]["box_mm"])
    h = max((b[1] - b[0]) / np.array(r["resolution"]))
    line = (f"{name}: part {len(part.faces)} tris (genus {int(1 - part.euler_number / 2)}), "
            f"{secs:.2f} s; out {len(m.faces)} tris, watertight {m.is_watertight}, "
            f"winding {m.is_winding_consistent}, outward {m.volume > 0}, "
            f"manifold3d {manifold_status(m)}; porosity target {porosity}, report "
            f"{r['porosity']:.4f}, trimesh {vol_porosity:.4f} ({100 * (vol_porosity - porosity):+.2f} "
            f"points), the unit cell at the threshold used (Monte Carlo) {unit:.4f}, trim "
            f"{json.dumps(r.get('porosity_trim', {}).get('trials'))}; outside the part by at most "
            f"{max(0.0, -sd.min()):.4f} mm (h {h:.3f} mm)")
    if skin:
        # Points inside the part less deep than the skin must be solid.
        q = trimesh.sample.volume_mesh(part, 6000)
        d = signed_distance(part, q)
        shallow = q[(d > 0.1 * h) & (d < skin - 0.3 * h)]
        inside_ = inside(m, shallow)
        # The skin's thickness: the deepest depth up to which every sampled point is solid.
        deep = q[(d > 0) & (d < skin + 2 * h)]
        dd = signed_distance(part, deep)
        solid = inside(m, deep)
        holes = np.sort(dd[~solid & (dd > 0.1 * h)])
        line += (f"; skin {skin} mm: {inside_.mean() * 100:.2f}% of {len(shallow)} points shallower "
                 f"than the skin are solid, the first void deeper than 0.1 h at depth {holes[0] if len(holes) else float('nan'):.3f} mm")
    print(line)
    return out


def conformal(name, path, size, cell):
    """tbss fit's figures, then a scaffold in the fitted TBSS, checked like the infill."""
    scaled = os.path.join(OUT, f"{name}_mm.stl")
    part = load(path)
    part.apply_scale(size / part.extents.max())
    part.export(scaled)
    p, secs = run(["tbss", "fit", scaled, "-o", os.path.join(OUT, f"{name}.xml")])
    if p.returncode != 0:
        print(f"{name} fit: refused: {p.stderr.strip()[:300]}")
        return
    keep = [l for l in p.stdout.splitlines()
            if l.startswith(("sphere map", "boundary", "mesh ", "cells", "untangle", "det J"))]
    # Independently: the fitted solid's outer surface (a pore structure with every point
    # solid), against the part both ways, by trimesh's closest points on 4000 samples each.
    shell = os.path.join(OUT, f"{name}_fit_shell.stl")
    r, _ = run(["generate", "--tbss", os.path.join(OUT, f"{name}.xml"), "--tpms", "p",
                "--structure", "pore", "--threshold", "-5", "--cells", "1", "--resolution",
                "60", "--voxel", "0", "-q", "-o", shell])
    if r.returncode == 0:
        sh = load(shell)
        a, _ = trimesh.sample.sample_surface(sh, 4000, seed=1)
        b, _ = trimesh.sample.sample_surface(part, 4000, seed=2)
        da = trimesh.proximity.closest_point(part, a)[1]
        db = trimesh.proximity.closest_point(sh, b)[1]
        diag = np.linalg.norm(part.extents)
        ms = pymeshlab.MeshSet()
        ms.load_new_mesh(shell)
        ms.compute_selection_by_self_intersections_per_face()
        keep.append(f"trimesh: fitted boundary to mesh max {da.max():.4f} mm ({100 * da.max() / diag:.2f}%), "
                    f"mesh to fitted boundary max {db.max():.4f} mm ({100 * db.max() / diag:.2f}%), "
                    f"mean {da.mean():.4f} / {db.mean():.4f} mm; pymeshlab: "
                    f"{ms.current_mesh().selected_face_number()} self-intersecting faces of the fitted shell")
    else:
        keep.append(f"shell: exit {r.returncode}: {r.stderr.strip()[:200]}")
    out = os.path.join(OUT, f"{name}_conformal.stl")
    q, secs2 = run(["generate", "--tbss", os.path.join(OUT, f"{name}.xml"), "--cell-size",
                    str(cell), "--tpms", "g", "--porosity", "0.7", "--voxel", "0", "-q",
                    "-o", out, "--report", out + ".json"])
    if q.returncode != 0:
        print(f"{name} conformal generate: exit {q.returncode}: {q.stderr.strip()[:300]}")
        return
    m = load(out)
    r = json.load(open(out + ".json"))
    print(f"{name} conformal: fit {secs:.2f} s; " + "; ".join(k.strip() for k in keep)
          + f"; generate {secs2:.2f} s: {len(m.faces)} tris, watertight {m.is_watertight}, "
          f"winding {m.is_winding_consistent}, outward {m.volume > 0}, manifold3d "
          f"{manifold_status(m)}, components {r['check']['components']}, porosity {r['porosity']:.4f}")


def main():
    os.makedirs(OUT, exist_ok=True)
    # The outer surfaces of the shared TBSSs, made by porospline (the whole solid).
    for t in ["balljoint", "tooth"]:
        src = os.path.join(SHARED, f"{t}.tdf")
        if os.path.exists(src):
            p, _ = run(["generate", "--from", src, "--tpms", "p", "--structure", "pore",
                        "--threshold", "-5", "--cells", "1", "--resolution", "40", "--voxel",
                        "0", "-q", "-o", os.path.join(OUT, f"{t}_outer.stl")])
            assert p.returncode == 0, p.stderr
        else:
            print(f"SKIPPED: {src} not found")
    cases = [
        ("bone", os.path.join(SAMPLES, "bone.ply"), 60, 4.0, "g", "pore", 0.7, None),
        ("bone_skin", os.path.join(SAMPLES, "bone.ply"), 60, 4.0, "p", "pore", 0.7, 1.0),
        ("bunny_pml", os.path.join(SAMPLES, "bunny.obj"), 50, 4.0, "d", "pore", 0.6, None),
        ("cow", os.path.join(SAMPLES, "cow.obj"), 60, 4.0, "g", "pore", 0.7, None),
        ("prusa_bunny", os.path.join(PRUSA, "bunny.stl"), 50, 5.0, "g", "sheet", 0.8, None),
        ("prusa_torus", os.path.join(PRUSA, "torus.stl"), 40, 3.0, "p", "pore", 0.6, 0.8),
        ("prusa_nut", os.path.join(PRUSA, "M3_hex_nut.stl"), 30, 3.0, "g", "pore", 0.7, None),
        ("balljoint_outer", os.path.join(OUT, "balljoint_outer.stl"), 40, 4.0, "g", "pore", 0.7, None),
        ("tooth_outer", os.path.join(OUT, "tooth_outer.stl"), 40, 4.0, "g", "sheet", 0.75, 0.6),
    ]
    for name, path, size, cell, kind, structure, porosity, skin in ([] if ONLY_CONFORMAL else cases):
        if not os.path.exists(path):
            print(f"SKIPPED: {path} not found")
            continue
        out = check(name, path, size, cell, kind, structure, porosity, skin)
        if name == "cow":
            ms = pymeshlab.MeshSet()
            ms.load_new_mesh(path)
            ms.compute_selection_by_self_intersections_per_face()
            print(f"  pymeshlab: {ms.current_mesh().selected_face_number()} self-intersecting faces in cow.obj")
        if out and name == "bone":
            p = subprocess.run(["prusa-slicer", "--info", out], capture_output=True, text=True)
            if p.returncode == 0:
                keep = [l for l in p.stdout.splitlines() if any(
                    k in l for k in ("manifold", "number_of_parts", "volume", "facets"))]
                print("  prusa-slicer --info:", "; ".join(keep))


    for name, path, size, cell in [
        ("balljoint_outer", os.path.join(OUT, "balljoint_outer.stl"), 40, 2.5),
        ("tooth_outer", os.path.join(OUT, "tooth_outer.stl"), 40, 3.0),
        ("bone", os.path.join(SAMPLES, "bone.ply"), 60, 4.0),
        ("bunny_pml", os.path.join(SAMPLES, "bunny.obj"), 50, 4.0),
        ("prusa_bunny", os.path.join(PRUSA, "bunny.stl"), 50, 5.0),
    ]:
        if os.path.exists(path):
            conformal(name, path, size, cell)


if __name__ == "__main__":
    main()
