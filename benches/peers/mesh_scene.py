"""Writes the peer race's mesh scene: Mitsuba's Cornell box (scenes/mitsuba_cornell_box.xml)
with its small block replaced by a bumpy icosphere of 81,920 triangles (blob.obj), loaded by
both renderers with face normals (flat shading), for #13's mesh target.

    python3 benches/peers/mesh_scene.py OUTDIR   # writes OUTDIR/blob.obj, OUTDIR/cornell_blob.xml
    benches/peers/run --xml OUTDIR/cornell_blob.xml --ref-spp 2048 --spp 256 ...
"""

import math
import os
import re
import sys

# The icosphere of the shipped meshes (scenes/meshes/generate.py), subdivided further.
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scenes", "meshes"))
from generate import icosphere  # noqa: E402

LEVELS = 6  # 20·4^6 = 81,920 triangles
RADIUS = 0.28
CENTRE = (0.335, -0.70, 0.38)  # where the small block stood; the bumps stay above the floor


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "target/peers/mesh"
    os.makedirs(out, exist_ok=True)
    verts, faces = icosphere(LEVELS)
    with open(os.path.join(out, "blob.obj"), "w") as f:
        f.write("# bumpy icosphere, %d triangles (benches/peers/mesh_scene.py)\n" % len(faces))
        for x, y, z in verts:
            # Smooth radial bumps of ±6%: detail at the scale of a few hundred triangles.
            r = RADIUS * (1.0 + 0.06 * math.sin(7 * x) * math.sin(7 * y + 1) * math.sin(7 * z + 2))
            f.write("v %.7f %.7f %.7f\n" % (CENTRE[0] + r * x, CENTRE[1] + r * y, CENTRE[2] + r * z))
        for a, b, c in faces:
            f.write("f %d %d %d\n" % (a + 1, b + 1, c + 1))
    here = os.path.dirname(os.path.abspath(__file__))
    xml = open(os.path.join(here, "..", "..", "scenes", "mitsuba_cornell_box.xml")).read()
    blob = ('<shape type="obj" id="blob">\n        <string name="filename" value="blob.obj"/>\n'
            '        <boolean name="face_normals" value="true"/>\n        <ref id="white"/>\n    </shape>')
    xml, n = re.subn(r'<shape type="cube" id="small-box">.*?</shape>', blob, xml, flags=re.S)
    assert n == 1, "scenes/mitsuba_cornell_box.xml has no small-box cube to replace"
    with open(os.path.join(out, "cornell_blob.xml"), "w") as f:
        f.write(xml)
    print("%s: %d triangles, %d vertices" % (os.path.join(out, "cornell_blob.xml"), len(faces), len(verts)))


if __name__ == "__main__":
    main()
