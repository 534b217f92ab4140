#!/usr/bin/env python3
"""Side-by-side TBSS evaluation: porospline against splinepy on the same volume and points.

Checks the values agree (an independent reference) and prints both timings and their ratio.
Needs: pip install splinepy numpy.  Run from the repository root:
    python3 scripts/compare_splinepy.py [../shared/data/balljoint.tdf]
"""
import subprocess, sys, time, os, tempfile
import xml.etree.ElementTree as ET
import numpy as np
import splinepy

src = sys.argv[1] if len(sys.argv) > 1 else "../shared/data/balljoint.tdf"
tmp = tempfile.mkdtemp()
xml = os.path.join(tmp, "tbss.xml")
subprocess.run(["cargo", "run", "--release", "-q", "--", "tbss", "export", src, xml], check=True)
root = ET.parse(xml).getroot()
geo = root.find("Geometry")
kvs, degs = [], []
for b in geo.find("Basis").findall("Basis"):
    kv = b.find("KnotVector")
    degs.append(int(kv.get("degree")))
    kvs.append([float(x) for x in kv.text.split()])
cps = np.array([float(x) for x in geo.find("coefs").text.split()]).reshape(-1, 3)  # u fastest
vol = splinepy.BSpline(degrees=degs, knot_vectors=kvs, control_points=cps)

rng = np.random.default_rng(42)
n = 1_000_000
pts = rng.random((n, 3))
pts_file = os.path.join(tmp, "points.bin")
pts.astype("<f8").tofile(pts_file)

g = np.linspace(0, 1, 101)
grid = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)

def best(f, reps=3):
    t = []
    for _ in range(reps):
        s = time.perf_counter(); f(); t.append(time.perf_counter() - s)
    return min(t)

rust = subprocess.run(["cargo", "run", "--release", "-q", "--example", "eval_timing", "--", src, pts_file, "5"],
                      check=True, capture_output=True, text=True).stdout.strip()
print("porospline:", rust)
r_pts = float(rust.split("best ")[1].split(" s")[0])
r_grid = float(rust.split("grid 101^3 best ")[1].split(" s")[0])

ref = vol.evaluate(pts)
mine = np.fromfile(pts_file + ".rust-values", dtype="<f8").reshape(-1, 3)
scale = np.abs(ref).max()
print(f"max |porospline - splinepy| = {np.abs(mine - ref).max():.3e} (coordinates up to {scale:.3e})")

for threads in (1, os.cpu_count()):
    splinepy.settings.NTHREADS = threads
    s_pts = best(lambda: vol.evaluate(pts))
    s_grid = best(lambda: vol.evaluate(grid))
    print(f"splinepy NTHREADS={threads}: 1e6 random points {s_pts:.4f} s, 101^3 grid {s_grid:.4f} s")
    print(f"  ratio splinepy/porospline: random points {s_pts / r_pts:.1f}x, grid {s_grid / r_grid:.1f}x")
