#!/usr/bin/env python3
"""Soak test: random valid designs through `porospline generate`, every output checked.

For each design (a built-in solid, a TPMS type, a structure, a constant or graded threshold
inside the type's valid range, for half the sheets a graded thickness with its band centred, cells and resolution, an output format) this runs `generate`,
then checks the mesh it wrote with `porospline check` (the library's check) and with trimesh
(watertight, consistent winding, positive volume, the volume the report gives).

    python3 scripts/soak.py [--count 200] [--seed 1] [--bin target/release/porospline] [--wide]

--wide also draws, for some designs, a porosity to reach instead of a threshold, --simplify
and --memory-budget 0 (streaming), and checks every output with manifold3d as well (a run
refused because the porosity cannot be reached is counted apart, with its message). Without it
a seed gives the same designs as before.

Needs numpy and trimesh (pip install numpy trimesh networkx lxml). Prints one line per
failure and a summary; exits 1 when any design failed. Not part of `cargo test`.
"""

import argparse
import json
import os
import random
import re
import subprocess
import sys
import tempfile
import time

import trimesh

SOLIDS = ["unit-cube", "box", "bent-beam", "tube", "ball"]
FORMATS = ["stl", "ply", "obj", "3mf"]


def valid_ranges(binary):
    """{type: {"pore": (lo, hi), "sheet": (lo, hi)}} from `porospline tpms list`."""
    text = subprocess.run([binary, "tpms", "list"], capture_output=True, text=True, check=True).stdout
    ranges, kind = {}, None
    for line in text.splitlines():
        if line and not line.startswith(" "):
            kind = line.split()[0]
        m = re.search(r"pore and rod \[([-\d.]+), ([-\d.]+)\], sheet \[([-\d.]+), ([-\d.]+)\]", line)
        if m and kind:
            a, b, c, d = map(float, m.groups())
            ranges[kind] = {"pore": (a, b), "rod": (a, b), "sheet": (c, d)}
    return ranges


def random_design(rng, ranges, wide=False):
    solid = rng.choice(SOLIDS)
    if solid == "box":
        solid = "box:%g,%g,%g" % tuple(round(rng.uniform(0.5, 30), 2) for _ in range(3))
    kind = rng.choice(sorted(ranges))
    structure = rng.choice(["pore", "rod", "sheet"])
    lo, hi = ranges[kind][structure]
    # Inside the valid range, away from its ends by a tenth of its width.
    m = 0.1 * (hi - lo)
    lo, hi = lo + m, hi - m
    cells = [rng.choice([1, 1, 2, 2, 3]) for _ in range(3)]
    per_cell = rng.randint(8, 20)
    resolution = [c * per_cell for c in cells]
    if rng.random() < 0.5 or hi - lo < 1e-9:
        threshold = "%.4f" % rng.uniform(lo, hi)
    else:
        axis = rng.choice("uvw")
        a, b = rng.uniform(lo, hi), rng.uniform(lo, hi)
        threshold = "%.4f + %.4f*%s" % (a, b - a, axis)
    extra = []
    if structure == "sheet" and rng.random() < 0.5:
        # A graded sheet: a thickness field along one axis, the band centred in the pore
        # valid range (both surfaces inside it).
        plo, phi = ranges[kind]["pore"]
        width, c0 = phi - plo, 0.5 * (plo + phi)
        t0, t1 = rng.uniform(0.1, 0.6) * width, rng.uniform(0.1, 0.6) * width
        axis = rng.choice("uvw")
        thickness = "%.4f + %.4f*%s" % (t0, t1 - t0, axis)
        threshold = "%.4f + 0.5*(%s)" % (c0, thickness)
        extra = ["--sheet-thickness", thickness]
    target = ["--threshold", threshold]
    if wide:
        if not extra and rng.random() < 0.3:
            target = ["--porosity", "%.3f" % rng.uniform(0.45, 0.8)]
        if rng.random() < 0.25:
            extra = extra + ["--simplify"]
        if rng.random() < 0.3:
            extra = extra + ["--memory-budget", "0"]
    args = [
        "--tbss", solid, "--tpms", kind, "--structure", structure,
        "--cells", ",".join(map(str, cells)),
        *target,
        "--resolution", ",".join(map(str, resolution)),
        *extra,
    ]
    return args, rng.choice(FORMATS)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--count", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--bin", default="target/release/porospline")
    ap.add_argument("--wide", action="store_true")
    opt = ap.parse_args()
    binary = os.path.abspath(opt.bin)
    ranges = valid_ranges(binary)
    rng = random.Random(opt.seed)
    failures, refused, triangles, start = [], [], 0, time.time()
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(opt.count):
            args, fmt = random_design(rng, ranges, opt.wide)
            out = os.path.join(tmp, "s%d.%s" % (i, fmt))
            rep = os.path.join(tmp, "s%d.json" % i)
            cmd = [binary, "generate", *args, "-o", out, "--report", rep, "-q"]
            r = subprocess.run(cmd, capture_output=True, text=True)
            what = " ".join(cmd[2:-5])
            if r.returncode != 0 and opt.wide and "--porosity" in args and "porosity" in r.stderr:
                refused.append("%d: %s: %s" % (i, what, r.stderr.strip()))
                continue
            if r.returncode != 0:
                failures.append("%d: generate exit %d: %s: %s" % (i, r.returncode, what, r.stderr.strip()))
                continue
            report = json.load(open(rep))
            c = subprocess.run([binary, "check", "--json", out], capture_output=True, text=True)
            check = json.loads(c.stdout) if c.stdout else {}
            if c.returncode != 0 or not check.get("ok"):
                failures.append("%d: porospline check failed: %s: %s" % (i, what, c.stdout + c.stderr))
                continue
            mesh = trimesh.load(out, force="mesh", process=fmt != "obj")
            if fmt == "stl":
                mesh.merge_vertices()
            problems = []
            if not mesh.is_watertight:
                problems.append("not watertight")
            if not mesh.is_winding_consistent:
                problems.append("winding inconsistent")
            vol = mesh.volume
            want = report["volume_solid"]
            if not vol > 0:
                problems.append("volume %g not positive (inward)" % vol)
            elif abs(vol - want) > 1e-4 * abs(want):
                problems.append("trimesh volume %.9g, report %.9g" % (vol, want))
            if len(mesh.faces) != report["triangles"]:
                problems.append("trimesh %d faces, report %d" % (len(mesh.faces), report["triangles"]))
            if opt.wide:
                import manifold3d
                import numpy as np
                m3 = manifold3d.Manifold(manifold3d.Mesh(
                    vert_properties=np.asarray(mesh.vertices, dtype=np.float32),
                    tri_verts=np.asarray(mesh.faces, dtype=np.uint32)))
                if m3.status() != manifold3d.Error.NoError:
                    problems.append("manifold3d: %s" % m3.status())
            if problems:
                failures.append("%d: trimesh: %s: %s" % (i, what, ", ".join(problems)))
            triangles += report["triangles"]
            os.remove(out)
    print("soak: %d designs, %d failed, %d refused (porosity out of reach), %d triangles checked, %.0f s (seed %d%s)" % (
        opt.count, len(failures), len(refused), triangles, time.time() - start, opt.seed,
        ", wide" if opt.wide else ""))
    for f in failures:
        print("  " + f)
    for f in refused:
        print("  refused " + f)
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
