#!/usr/bin/env python3
"""Soak test of the way in for a user's own surface mesh: random closed parts through
`porospline generate --mesh` (infill, sometimes `--conformal`), every output checked with
independent tools, and broken parts checked for a clean refusal.

A part is one of: a box, an ellipsoid, a cylinder, a capsule, a torus (genus 1), the convex
hull of random points, or a manifold3d union or difference of two of those (non-convex, with
dents, holes through or cavities; its largest body, or all of it: several bodies, a cavity); turned and moved at random (up to 500 mm from the origin),
written in mm, cm, m or inches (given with --unit; a 3MF states it in its model instead), with its winding reversed one time in five,
as binary or ASCII STL, binary or ASCII PLY, OBJ or 3MF (an OBJ or PLY sometimes as a triangle
soup, each triangle with corners of its own). The design: a TPMS type and
structure, a cell size from a fifth to a half of the part's smallest side... (see
`random_design`), a porosity or a threshold, sometimes a skin, --simplify or streaming.

A run that succeeds must give a mesh that trimesh finds watertight, consistently wound, of
positive volume equal to the report's; that manifold3d accepts; and (infill) whose vertices lie
inside the part (trimesh's signed distance, at most a grid spacing outside; sharp creases
are rounded by up to about half of one) and whose
volume is at most the part's; and (infill with a porosity target, trimmed, not simplified) whose
porosity in the part, its volume against the part's, is within 0.005 of the target; and
(infill) whose measured pores' p90 is no wider than a unit cell's diagonal. A run may refuse (a porosity out of reach, a part too thin for a
cell): it must then say why on standard error, exit 1 or 2 (never a panic), and leave no
output. One part in six is broken on purpose (a hole, two overlapping shells, a NaN, a
truncated file, bytes of noise, a flipped triangle): it must be refused that way, its message
naming the file (a flipped triangle may be turned back and noise may land harmlessly in a
coordinate: then the output is checked as above, but not against the part).

    python3 scripts/soak_mesh.py [--count 150] [--seed 1] [--bin target/release/porospline]

Needs numpy, trimesh, manifold3d, rtree, scipy, networkx, lxml (pip install ...). Prints
one line per failure and a summary; exits 1 when any run failed. Not part of `cargo test`.
"""

import argparse
import json
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile

import numpy as np
import trimesh
import manifold3d

TPMS = ["p", "d", "g", "iwp", "g-authors"]
UNITS = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4}
FORMATS = ["stl", "stl_ascii", "ply", "ply_ascii", "obj", "3mf"]
BROKEN = ["hole", "overlap", "nan", "truncated", "noise", "flipped"]


def to_manifold(m):
    return manifold3d.Manifold(manifold3d.Mesh(
        vert_properties=np.asarray(m.vertices, dtype=np.float32),
        tri_verts=np.asarray(m.faces, dtype=np.uint32)))


def from_manifold(m):
    g = m.to_mesh()
    return trimesh.Trimesh(np.asarray(g.vert_properties)[:, :3], np.asarray(g.tri_verts))


def primitive(rng, size):
    """A closed primitive about `size` mm across, centred near the origin; its genus."""
    kind = rng.choice(["box", "ellipsoid", "cylinder", "capsule", "torus", "hull"])
    s = lambda lo, hi: size * rng.uniform(lo, hi)
    if kind == "box":
        return trimesh.creation.box((s(0.4, 1), s(0.4, 1), s(0.4, 1))), 0, kind
    if kind == "ellipsoid":
        m = trimesh.creation.icosphere(subdivisions=rng.randint(2, 4), radius=0.5)
        m.apply_scale((s(0.5, 1), s(0.5, 1), s(0.5, 1)))
        return m, 0, kind
    if kind == "cylinder":
        return trimesh.creation.cylinder(radius=s(0.2, 0.5), height=s(0.4, 1),
                                         sections=rng.randint(12, 64)), 0, kind
    if kind == "capsule":
        return trimesh.creation.capsule(height=s(0.2, 0.6), radius=s(0.15, 0.3),
                                        count=[rng.randint(12, 32)] * 2), 0, kind
    if kind == "torus":
        r = s(0.3, 0.4)
        return trimesh.creation.torus(major_radius=r, minor_radius=r * rng.uniform(0.3, 0.6),
                                      major_sections=rng.randint(24, 64),
                                      minor_sections=rng.randint(12, 32)), 1, kind
    pts = np.array([[rng.gauss(0, 1) for _ in range(3)] for _ in range(rng.randint(8, 60))])
    pts *= size / (2 * np.abs(pts).max())
    return trimesh.convex.convex_hull(pts), 0, kind


def random_part(rng):
    """A closed part in mm, its genus (None when not known) and a description."""
    size = rng.choice([3, 8, 15, 25, 40, 80])
    a, genus, what = primitive(rng, size)
    if rng.random() < 0.35:
        b, _, w2 = primitive(rng, size * rng.uniform(0.4, 0.9))
        b.apply_translation([size * rng.uniform(-0.4, 0.4) for _ in range(3)])
        op = rng.choice(["union", "difference"])
        ma, mb = to_manifold(a), to_manifold(b)
        r = ma + mb if op == "union" else ma - mb
        if r.num_tri() > 0:
            if rng.random() < 0.6:
                pieces = r.decompose()
                r = max(pieces, key=lambda p: p.volume())  # one body
                what = "%s %s %s" % (what, op, w2)
            else:
                # All of it: several bodies, or a body with a cavity.
                what = "%s %s %s (whole)" % (what, op, w2)
            a, genus = from_manifold(r), None
    a.apply_transform(trimesh.transformations.random_rotation_matrix(
        np.array([rng.random() for _ in range(3)])))
    if rng.random() < 0.3:
        a.apply_translation([rng.uniform(-500, 500) for _ in range(3)])
    return a, genus, what


def write_part(rng, mesh, path, fmt):
    if fmt in ("obj", "ply", "ply_ascii") and rng.random() < 0.15:
        # A triangle soup: every triangle its own corners.
        v = mesh.vertices[mesh.faces].reshape(-1, 3)
        mesh = trimesh.Trimesh(v, np.arange(len(v)).reshape(-1, 3), process=False)
    if fmt == "stl":
        mesh.export(path, file_type="stl")
    elif fmt == "stl_ascii":
        mesh.export(path, file_type="stl_ascii")
    elif fmt == "ply":
        mesh.export(path, file_type="ply", encoding="binary")
    elif fmt == "ply_ascii":
        mesh.export(path, file_type="ply", encoding="ascii")
    elif fmt == "obj":
        mesh.export(path, file_type="obj", include_normals=False, include_texture=False)
    else:
        mesh.export(path, file_type="3mf")


THREEMF_UNITS = {"mm": "millimeter", "cm": "centimeter", "m": "meter", "in": "inch"}


def state_3mf_unit(path, unit):
    """Rewrites a 3MF's model to state `unit` (trimesh writes millimeter whatever the
    coordinates are): a 3MF is read in its own unit, and --unit is refused for it."""
    src = zipfile.ZipFile(path)
    items = [(i, src.read(i.filename)) for i in src.infolist()]
    src.close()
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as out:
        for info, data in items:
            if info.filename.endswith(".model"):
                data = data.replace(b'unit="millimeter"', b'unit="%s"' % THREEMF_UNITS[unit].encode())
            out.writestr(info, data)


def break_part(rng, mesh, path, fmt, how):
    """Writes `mesh` to `path` broken as `how`."""
    m = mesh.copy()
    if how == "hole":
        keep = np.ones(len(m.faces), bool)
        keep[rng.randrange(len(m.faces))] = False
        m.update_faces(keep)
    elif how == "overlap":
        # A copy moved by a part of the box's extents, as little as it takes for the two to
        # overlap: a thin turned part (a plate at a slant) moved by 0.3 of its box can miss
        # its copy, and two disjoint bodies are a valid part (seed 8, part 4).
        solid = manifold3d.Manifold(manifold3d.Mesh(np.asarray(m.vertices, np.float32),
                                                    np.asarray(m.faces, np.uint32)))
        for f in (0.3, 0.1, 0.03):
            other = m.copy()
            other.apply_translation(f * m.extents)
            moved = manifold3d.Manifold(manifold3d.Mesh(np.asarray(other.vertices, np.float32),
                                                        np.asarray(other.faces, np.uint32)))
            if (solid ^ moved).volume() > 1e-3 * solid.volume():
                break
        m = trimesh.util.concatenate([m, other])
    elif how == "nan":
        v = m.vertices.copy()
        v[rng.randrange(len(v))] = np.nan
        m = trimesh.Trimesh(v, m.faces, process=False)
    elif how == "flipped":
        f = m.faces.copy()
        k = rng.randrange(len(f))
        f[k] = f[k][::-1]
        m = trimesh.Trimesh(m.vertices, f, process=False)
    write_part(rng, m, path, fmt)
    if how == "truncated":
        data = open(path, "rb").read()
        open(path, "wb").write(data[: int(len(data) * rng.uniform(0.3, 0.9))])
    elif how == "noise":
        data = bytearray(open(path, "rb").read())
        start = rng.randrange(len(data) // 4, len(data))
        for k in range(start, min(len(data), start + 64)):
            data[k] = rng.randrange(256)
        open(path, "wb").write(bytes(data))


def random_design(rng, part, genus):
    """Arguments for `generate` (besides the part and outputs), and whether conformal."""
    smallest = float(min(part.extents))
    cell = smallest * rng.uniform(0.2, 0.5)
    # At most about 12 cells along the longest side, so that a run takes seconds.
    cell = max(cell, float(max(part.extents)) / 12)
    kind = rng.choice(TPMS)
    structure = rng.choice(["pore", "pore", "rod", "sheet"])
    args = ["--tpms", kind, "--structure", structure, "--cell-size", "%.4g" % cell]
    conformal = genus == 0 and rng.random() < 0.25
    if conformal:
        args.append("--conformal")
    if rng.random() < 0.6:
        args += ["--porosity", "%.3f" % rng.uniform(0.45, 0.8)]
    else:
        args += ["--threshold", "%.3f" % (rng.uniform(-0.4, 0.4) if structure != "sheet"
                                          else rng.uniform(-0.2, 0.2))]
    if not conformal and rng.random() < 0.3:
        args += ["--skin", "%.3g" % (smallest * rng.uniform(0.02, 0.08))]
    if rng.random() < 0.15:
        args.append("--simplify")
    if rng.random() < 0.15:
        args += ["--memory-budget", "0"]
    return args, conformal


# Infill runs whose trimmed porosity was measured against the target.
TRIMS_CHECKED = [0]


def check_output(binary, out, fmt, report, part_mm, conformal, cell):
    problems = []
    c = subprocess.run([binary, "check", "--json", out], capture_output=True, text=True)
    check = json.loads(c.stdout) if c.stdout else {}
    if c.returncode != 0 or not check.get("ok"):
        problems.append("porospline check: %s" % (c.stdout + c.stderr)[:300])
    mesh = trimesh.load(out, force="mesh", process=fmt != "obj")
    if fmt == "stl":
        mesh.merge_vertices()
    if not mesh.is_watertight:
        problems.append("not watertight")
    if not mesh.is_winding_consistent:
        problems.append("winding inconsistent")
    vol, want = mesh.volume, report["volume_solid"]
    if not vol > 0:
        problems.append("volume %g not positive" % vol)
    elif abs(vol - want) > 1e-4 * abs(want):
        problems.append("trimesh volume %.9g, report %.9g" % (vol, want))
    m3 = to_manifold(mesh)
    if m3.status() != manifold3d.Error.NoError:
        problems.append("manifold3d: %s" % m3.status())
    h = max(e / n for e, n in zip(np.asarray(report["part"]["box_mm"][1]) -
                                  np.asarray(report["part"]["box_mm"][0]), report["resolution"])) \
        if "part" in report and "box_mm" in report["part"] else None
    if part_mm is not None and not conformal and h:
        # Inside the part: the output's vertices (a sample) by trimesh's signed distance
        # (positive inside).
        rs = np.random.default_rng(0)
        idx = rs.choice(len(mesh.vertices), size=min(3000, len(mesh.vertices)), replace=False)
        d = trimesh.proximity.signed_distance(part_mm, mesh.vertices[idx])
        worst = -float(d.min())
        # Linear interpolation rounds the part's sharp concave creases (a union's groove, a
        # thin fin) by up to about half a grid spacing: 0.54 h seen (seed 6, a 2.5 mm part).
        if worst > h:
            problems.append("a vertex %.3g mm outside the part (grid spacing %.3g mm)" % (worst, h))
        if vol > part_mm.volume * (1 + 1e-3):
            problems.append("solid %.6g mm^3 more than the part's %.6g" % (vol, part_mm.volume))
        # The pores are measured in the part: none wider than a unit cell's diagonal (the
        # void between the part and its box once counted, 15.7 mm for 4 mm cells).
        pore = report.get("thickness", {}).get("pore_mm", {}).get("p90")
        if pore is not None and pore > 3 ** 0.5 * cell:
            problems.append("pores p90 %.3g mm, over a %.3g mm cell's diagonal" % (pore, cell))
        # A porosity target trimmed on the mesh holds in the part, measured here: the
        # output's volume against the part's (a simplification moves it by its volume change).
        trim = report.get("porosity_trim")
        if trim and not trim["clamped"] and "simplify" not in report:
            TRIMS_CHECKED[0] += 1
            got = 1 - vol / part_mm.volume
            if abs(got - trim["target"]) > 0.005:
                problems.append("porosity %.4f in the part (trimesh) against the target %.4f"
                                % (got, trim["target"]))
    if part_mm is not None and conformal:
        # The scaffold lies in the fitted solid, which follows the part: its box may not pass
        # the part's by more than 2 % of the part's size, and may fall short of it by at most
        # a cell (a sheet or pore need not reach a sharp corner).
        lo, hi = mesh.bounds
        plo, phi = part_mm.bounds
        size = float(max(part_mm.extents))
        over = float(max((plo - lo).max(), (hi - phi).max()))
        short = float(max((lo - plo).max(), (phi - hi).max()))
        if over > 0.02 * size or short > cell:
            problems.append("conformal box %.3g mm past the part's, %.3g mm short of it (size %.3g, cell %.3g)"
                            % (over, short, size, cell))
    return problems, len(mesh.faces)


def keep(folder, *paths):
    if folder:
        os.makedirs(folder, exist_ok=True)
        for p in paths:
            if os.path.exists(p):
                shutil.copy(p, folder)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--count", type=int, default=150)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--bin", default="target/release/porospline")
    ap.add_argument("--keep", help="copy each failing run's part and output into this folder")
    opt = ap.parse_args()
    binary = os.path.abspath(opt.bin)
    rng = random.Random(opt.seed)
    failures, refused, broken_ok, made, triangles = [], [], 0, 0, 0
    start = time.time()
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(opt.count):
            part, genus, what = random_part(rng)
            unit = rng.choice(list(UNITS))
            fmt = rng.choice(FORMATS)
            ext = fmt.split("_")[0]
            written = part.copy()
            written.apply_scale(1.0 / UNITS[unit])
            if rng.random() < 0.2:
                written.invert()
            src = os.path.join(tmp, "part%d.%s" % (i, ext))
            how = rng.choice(BROKEN) if rng.random() < 1 / 6 else None
            if how == "truncated" and ext == "3mf":
                how = "noise"
            if how:
                break_part(rng, written, src, fmt, how)
            else:
                write_part(rng, written, src, fmt)
            unit_args = ["--unit", unit]
            if ext == "3mf" and how not in ("truncated", "noise"):
                state_3mf_unit(src, unit)
                unit_args = []
            args, conformal = random_design(rng, part, genus)
            out_fmt = rng.choice(["stl", "ply", "obj", "3mf"])
            out = os.path.join(tmp, "out%d.%s" % (i, out_fmt))
            rep = os.path.join(tmp, "out%d.json" % i)
            cmd = [binary, "generate", "--mesh", src, *unit_args, *args,
                   "-o", out, "--report", rep, "-q"]
            label = "%d: %s (%s, %s%s) %s" % (i, what, fmt, unit,
                                              ", broken: " + how if how else "",
                                              " ".join(args))
            t0 = time.time()
            try:
                r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
            except subprocess.TimeoutExpired:
                failures.append("%s: timed out" % label)
                continue
            seconds = time.time() - t0
            left = [p for p in (out, rep) if os.path.exists(p)]
            if r.returncode != 0:
                msg = r.stderr.strip().splitlines()[-1] if r.stderr.strip() else ""
                bad = []
                if r.returncode not in (1, 2) or "panicked" in r.stderr:
                    bad.append("exit %d" % r.returncode)
                if not msg:
                    bad.append("no message")
                if left:
                    bad.append("left %s" % left)
                # A flipped triangle may be turned back, noise may be harmless: those may be
                # refused for the design's own reasons, which need not name the part.
                if how and how not in ("flipped", "noise") and os.path.basename(src) not in r.stderr:
                    bad.append("the message does not name the file")
                if bad:
                    failures.append("%s: refused badly (%s): %s" % (label, ", ".join(bad), msg))
                    keep(opt.keep, src)
                elif how:
                    broken_ok += 1
                else:
                    refused.append("%s: %s" % (label, msg))
                for p in left:
                    os.remove(p)
                continue
            if how and how not in ("flipped", "noise"):
                failures.append("%s: a broken part was accepted" % label)
                keep(opt.keep, src, out, rep)
                continue
            # A flipped triangle may be turned back, and noise may land in coordinates and
            # leave a valid part: the output is checked, not its place.
            report = json.load(open(rep))
            cell = float(args[args.index("--cell-size") + 1])
            problems, n = check_output(binary, out, out_fmt, report, None if how else part,
                                       conformal, cell)
            if seconds > 60:
                problems.append("took %.0f s" % seconds)
            if problems:
                failures.append("%s: %s" % (label, "; ".join(problems)))
                keep(opt.keep, src, out, rep)
            made += 1
            triangles += n
            os.remove(out)
            os.remove(rep)
    print("soak_mesh: %d parts, %d made and checked, %d broken ones refused cleanly, %d refused, "
          "%d failed, %d triangles checked, %d trimmed porosities measured, %.0f s (seed %d)" % (
              opt.count, made, broken_ok, len(refused), len(failures), triangles,
              TRIMS_CHECKED[0], time.time() - start, opt.seed))
    for f in failures:
        print("  FAILED " + f)
    for f in refused:
        print("  refused " + f)
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
