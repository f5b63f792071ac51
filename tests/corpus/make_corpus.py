#!/usr/bin/env python3
"""Writes the bad-input corpus (scenes, images, meshes) that tests/test_corpus.cpp runs through
the caustica CLI. The files are committed; this script documents how each was made."""
import json, os, struct, zlib

here = os.path.dirname(os.path.abspath(__file__))

def png(width, height, pixels=None, bit_depth=8):
    """A grey PNG; pixels is a list of rows of ints, or None for a header and a token IDAT."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xffffffff)
    out = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, bit_depth, 0, 0, 0, 0))
    if pixels is not None:
        raw = b"".join(b"\x00" + bytes(row) for row in pixels)
        out += chunk(b"IDAT", zlib.compress(raw))
    else:
        out += chunk(b"IDAT", zlib.compress(b"\x00" * 16))  # far too little for the header's size
    return out + chunk(b"IEND", b"")

def write(rel, data):
    with open(os.path.join(here, rel), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())

good = png(8, 8, [[255] * 8 for _ in range(8)])
write("images/white.png", good)
write("images/one_by_one.png", png(1, 1, [[200]]))
write("images/black.png", png(8, 8, [[0] * 8 for _ in range(8)]))
write("images/zero_byte.png", b"")
write("images/truncated.png", good[:45])
write("images/corrupt.png", good[:33] + b"\x00\x00\x00\x10IDAT" + b"garbage-garbage!" + b"\x00" * 4)
write("images/not_an_image.png", "this is a text file, not an image\n")
write("images/zero_size.png", png(0, 0, []))
write("images/huge_header.png", png(50000, 50000))

def scene(image="../images/white.png", **edits):
    s = {"object": {"width": 20, "height": 20, "cells": [8, 8], "thickness": 5, "ior": 1.49,
                    "max_tilt_deg": 20, "min_thickness": 1},
         "patterns": [{"name": "p", "image": image, "distance": 100, "size": [20, 20]}],
         "trace": {"rays_per_cell": 4}}
    for path, value in edits.items():
        node = s
        keys = path.split("__")
        for k in keys[:-1]:
            node = node[int(k)] if k.isdigit() else node[k]
        last = keys[-1]
        if value is DELETE:
            del node[last]
        elif last.isdigit():
            node[int(last)] = value
        else:
            node[last] = value
    return json.dumps(s, indent=2)

DELETE = object()
write("scenes/ok.json", scene())
write("scenes/one_by_one_image.json", scene("../images/one_by_one.png"))
write("scenes/malformed.json", scene()[:-20])
write("scenes/wrong_type.json", scene(object__width="wide"))
write("scenes/unknown_field.json", scene(object__colour="blue"))
write("scenes/nan_literal.json", scene().replace('"distance": 100', '"distance": NaN'))
write("scenes/infinite.json", scene().replace('"distance": 100', '"distance": 1e999'))
write("scenes/zero_width.json", scene(object__width=0))
write("scenes/negative_distance.json", scene(patterns__0__distance=-5))
write("scenes/zero_size.json", scene(patterns__0__size=[0, 20]))
write("scenes/ior_one.json", scene(object__ior=1.0))
write("scenes/zero_density.json", scene(object__density=0))
write("scenes/zero_cells.json", scene(object__cells=[0, 8]))
write("scenes/too_big_for_memory.json", scene(object__cells=[4096, 4096]))
write("scenes/missing_image.json", scene("../images/nothing_here.png"))
write("scenes/zero_byte_image.json", scene("../images/zero_byte.png"))
write("scenes/truncated_image.json", scene("../images/truncated.png"))
write("scenes/corrupt_image.json", scene("../images/corrupt.png"))
write("scenes/not_an_image.json", scene("../images/not_an_image.png"))
write("scenes/zero_size_image.json", scene("../images/zero_size.png"))
write("scenes/huge_header_image.json", scene("../images/huge_header.png"))
write("scenes/black_image.json", scene("../images/black.png"))
write("scenes/empty.json", "")

# Lights (docs/scene.md): a lamp in front of the object, a negative LED diameter, a pattern that
# names no light or an unknown one, and lights the chosen solver does not design for.
write("scenes/light_in_front.json", scene(light={"type": "point", "position": [0, 0, 50]}))
write("scenes/negative_diameter.json",
      scene(light={"type": "point", "position": [0, 0, -300], "diameter": -2}))
two_lights = [{"name": "a"}, {"name": "b", "type": "point", "position": [0, 0, -200]}]
write("scenes/pattern_without_light.json", scene(lights=two_lights))
write("scenes/unknown_light.json", scene(lights=two_lights, patterns__0__light="lamp"))
write("scenes/mirror_lit_from_behind.json",
      scene(object__mode="mirror", light={"direction": [0, 0, 1]}))
write("scenes/mirror_joint_pmf.json", scene(object__mode="mirror", solver={"name": "joint-pmf"}))
# Outlines: a polygon that crosses itself (a bow tie), one that misses the object.
write("scenes/self_intersecting_outline.json",
      scene(object__outline={"type": "polygon", "points": [[-8, -5], [8, 5], [8, -5], [-8, 6]]}))
write("scenes/outline_misses_object.json",
      scene(object__outline={"type": "polygon", "points": [[50, 50], [60, 50], [55, 60]]}))
# Mask outlines: nothing lit, two pieces (diagonal neighbours do not join), one lit pixel of a
# 100 x 100 mask that no cell's samples see (the inside misses the aperture's cells).
write("images/diagonal.png", png(4, 4, [[0, 0, 0, 0], [0, 255, 0, 0], [0, 0, 255, 0], [0, 0, 0, 0]]))
write("images/speck.png", png(100, 100, [[255 if (x, y) == (37, 37) else 0 for x in range(100)] for y in range(100)]))
write("scenes/mask_empty.json", scene(object__outline={"type": "mask", "image": "../images/black.png"}))
write("scenes/mask_two_pieces.json",
      scene(object__outline={"type": "mask", "image": "../images/diagonal.png"}))
write("scenes/mask_misses_cells.json",
      scene(object__outline={"type": "mask", "image": "../images/speck.png"}))
write("scenes/point_light_joint_pmf.json",
      scene(light={"type": "point", "position": [0, 0, -300]}, solver={"name": "joint-pmf"}))


tri = struct.pack("<12fH", 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0)
write("meshes/truncated.stl", b"\0" * 80 + struct.pack("<I", 4) + tri * 3 + tri[:20])
write("meshes/wrong_count.stl", b"\0" * 80 + struct.pack("<I", 7) + tri * 4)
write("meshes/nan_vertex.stl", b"\0" * 80 + struct.pack("<I", 1) + struct.pack("<12fH", 0, 0, 1, float("nan"), 0, 0, 1, 0, 0, 0, 1, 0, 0))
write("meshes/garbage_ascii.stl", "solid junk\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 zero 0\n")
write("meshes/zero_byte.stl", b"")
# Found by fuzz_mesh: OpenMesh's PLY reader looped forever on this header (unknown keyword).
write("meshes/ply_unknown_keyword.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y"
      + b"\x00" * 8 + b"\n1 0 0\n0 1 0\n3 0 1 2\n")
write("meshes/ply_huge_count.ply", "ply\nformat ascii 1.0\nelement vertex 2000000000\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n")
write("meshes/off_huge_count.off", "OFF\n900000000 900000000 0\n0 0 0\n")
