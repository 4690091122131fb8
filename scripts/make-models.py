#!/usr/bin/env python3
"""Writes the shipped part meshes (ASCII PLY, millimetres, part frame = mesh frame, axis = z).

Sizes are typical of the real parts: a cheese (cylindrical) yarn bobbin of 120 mm diameter and
150 mm traverse on a 50 mm core tube, a tower (conical) bobbin, and a 50 mm cube block.
Run from the repository root: scripts/make-models.py firmware_cfg/models
"""
import math
import os
import sys

SEGMENTS = 48


class Mesh:
    def __init__(self):
        self.v, self.f = [], []

    def ring(self, r, z):
        base = len(self.v)
        for i in range(SEGMENTS):
            a = 2 * math.pi * i / SEGMENTS
            self.v.append((r * math.cos(a), r * math.sin(a), z))
        return base

    def band(self, lower, upper, outward=True):
        """Quads between two rings. outward=True: side bands face away from the axis; annuli
        (inner ring first, same z) face -z."""
        for i in range(SEGMENTS):
            j = (i + 1) % SEGMENTS
            a, b, c, d = lower + i, lower + j, upper + j, upper + i
            if outward:
                self.f += [(a, b, c), (a, c, d)]
            else:
                self.f += [(a, c, b), (a, d, c)]

    def write(self, path, comment):
        with open(path, "w") as out:
            out.write("ply\nformat ascii 1.0\ncomment %s\ncomment units: millimetres\n" % comment)
            out.write("element vertex %d\nproperty float x\nproperty float y\nproperty float z\n" % len(self.v))
            out.write("element face %d\nproperty list uchar int vertex_indices\nend_header\n" % len(self.f))
            for x, y, z in self.v:
                out.write("%.4f %.4f %.4f\n" % (x, y, z))
            for f in self.f:
                out.write("3 %d %d %d\n" % f)


def bobbin(r_bottom, r_top, half_length, tube_out, tube_in, tube_over):
    """Yarn body (cylinder or frustum) on a hollow core tube that sticks out at both ends."""
    m = Mesh()
    zt = half_length + tube_over
    body_bottom, body_top = m.ring(r_bottom, -half_length), m.ring(r_top, half_length)
    m.band(body_bottom, body_top, True)
    # Body end faces: annuli between the tube and the yarn, facing -z and +z.
    tube_bottom_at_body, tube_top_at_body = m.ring(tube_out, -half_length), m.ring(tube_out, half_length)
    m.band(tube_bottom_at_body, body_bottom, True)  # bottom annulus faces -z
    m.band(tube_top_at_body, body_top, False)  # top annulus faces +z
    # Tube outside beyond the body.
    tube_bottom_end, tube_top_end = m.ring(tube_out, -zt), m.ring(tube_out, zt)
    m.band(tube_bottom_end, tube_bottom_at_body, True)
    m.band(tube_top_at_body, tube_top_end, True)
    # Tube end annuli and bore.
    bore_bottom, bore_top = m.ring(tube_in, -zt), m.ring(tube_in, zt)
    m.band(bore_bottom, tube_bottom_end, True)
    m.band(bore_top, tube_top_end, False)
    m.band(bore_bottom, bore_top, False)  # bore faces the axis
    return m


def cube(size):
    h = size / 2.0
    m = Mesh()
    m.v = [(x, y, z) for z in (-h, h) for y in (-h, h) for x in (-h, h)]
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    for a, b, c, d in quads:
        m.f += [(a, b, c), (a, c, d)]
    return m


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "firmware_cfg/models"
    os.makedirs(out, exist_ok=True)
    bobbin(60, 60, 75, 25, 20, 5).write(os.path.join(out, "cheese_bobbin.ply"),
                                        "cheese yarn bobbin: 120 mm diameter, 150 mm long, 50 mm core tube")
    bobbin(55, 32, 75, 22, 18, 5).write(os.path.join(out, "tower_bobbin.ply"),
                                        "tower (conical) yarn bobbin: 110 to 64 mm diameter, 150 mm long")
    cube(50).write(os.path.join(out, "cube_block.ply"), "50 mm cube block")


if __name__ == "__main__":
    main()
