#!/usr/bin/env python3
"""Writes the broken meshes in meshes/broken/ that the report tests read (ASCII STL, OBJ, PLY).
Each is a 10 mm cube with one defect; the expected counts are in tests/test_report.cpp."""
import os
here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "broken")
os.makedirs(here, exist_ok=True)

def cube(o=(0, 0, 0), s=10.0):
    x, y, z = o
    V = [(x, y, z), (x + s, y, z), (x + s, y + s, z), (x, y + s, z),
         (x, y, z + s), (x + s, y, z + s), (x + s, y + s, z + s), (x, y + s, z + s)]
    T = [(0, 2, 1), (0, 3, 2), (4, 5, 6), (4, 6, 7), (0, 1, 5), (0, 5, 4),
         (1, 2, 6), (1, 6, 5), (2, 3, 7), (2, 7, 6), (3, 0, 4), (3, 4, 7)]
    return [[V[i] for i in t] for t in T]

def stl(name, tris):
    with open(os.path.join(here, name), "w") as f:
        f.write("solid %s\n" % name)
        for t in tris:
            f.write(" facet normal 0 0 0\n  outer loop\n")
            for p in t:
                f.write("   vertex %r %r %r\n" % p)
            f.write("  endloop\n endfacet\n")
        f.write("endsolid %s\n" % name)

def obj(name, tris):
    verts, idx = [], {}
    faces = []
    for t in tris:
        face = []
        for p in t:
            if p not in idx:
                idx[p] = len(verts) + 1
                verts.append(p)
            face.append(idx[p])
        faces.append(face)
    with open(os.path.join(here, name), "w") as f:
        for v in verts:
            f.write("v %r %r %r\n" % v)
        for fc in faces:
            f.write("f %d %d %d\n" % tuple(fc))

def ply(name, tris):
    verts, idx, faces = [], {}, []
    for t in tris:
        face = []
        for p in t:
            if p not in idx:
                idx[p] = len(verts)
                verts.append(p)
            face.append(idx[p])
        faces.append(face)
    with open(os.path.join(here, name), "w") as f:
        f.write("ply\nformat ascii 1.0\nelement vertex %d\nproperty float x\nproperty float y\nproperty float z\n" % len(verts))
        f.write("element face %d\nproperty list uchar int vertex_indices\nend_header\n" % len(faces))
        for v in verts:
            f.write("%r %r %r\n" % v)
        for fc in faces:
            f.write("3 %d %d %d\n" % tuple(fc))

c = cube()
stl("good_cube.stl", c)
stl("open_box.stl", c[:-1])                                          # one triangle missing: 3 border edges
stl("flipped.stl", [[t[0], t[2], t[1]] for t in c])                  # closed, inward
stl("two_parts.stl", c + cube((20, 0, 0)))                           # 2 components
obj("self_intersecting.obj", c + cube((5, 5, 5)))                    # two overlapping cubes
stl("degenerate.stl", c + [[(0, 0, 0), (5, 0, 0), (10, 0, 0)]])      # a zero-area triangle
ply("non_manifold.ply", c + [[(0, 0, 0), (10, 0, 0), (5, -5, 5)]])   # a fin: an edge with 3 faces
