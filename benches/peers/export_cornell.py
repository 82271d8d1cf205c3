"""Writes Mitsuba 3's own `mi.cornell_box()` as a radiant scene file, from the loaded scene.

Every number comes out of Mitsuba (its float32 vertices, the camera's transform and field of
view, the reflectances and the light's radiance) and is written as the f64 value of that
float32, so radiant parses the very same float32. Mitsuba's rectangles and cube faces are
triangle pairs whose corners are planar quads: each pair becomes one radiant quad with the
pair's orientation (so the one-sided light still faces down). Mitsuba's `diffuse` reflects on
its front only (black from behind, which matters on the back of the light, 0.01 below the
ceiling): such materials are written with `two_sided = false`.

    python export_cornell.py OUT.toml
"""
import sys

import mitsuba as mi
import numpy as np

mi.set_variant("scalar_rgb")


def f32(x):
    return repr(float(np.float32(x)))


def vec(v):
    return "[" + ", ".join(f32(x) for x in v) + "]"


def quads_of(faces):
    """Joins consecutive triangles that share an edge into quads (cyclic vertex order that
    keeps the triangles' orientation); a triangle without a partner stays a triangle."""
    quads, tris, i = [], [], 0
    while i < len(faces):
        a = list(faces[i])
        b = list(faces[i + 1]) if i + 1 < len(faces) else None
        joined = None
        if b is not None:
            b_edges = {(b[k], b[(k + 1) % 3]): b[(k + 2) % 3] for k in range(3)}
            for k in range(3):
                x, y, w = a[k], a[(k + 1) % 3], a[(k + 2) % 3]
                if (y, x) in b_edges:
                    joined = [x, b_edges[(y, x)], y, w]
                    break
        if joined:
            quads.append(joined)
            i += 2
        else:
            tris.append(a)
            i += 1
    return quads, tris


def main(out):
    d = mi.cornell_box()
    scene = mi.load_dict(d)
    lines = [
        "# Mitsuba 3's `mi.cornell_box()`, written from the loaded scene by",
        "# benches/peers/export_cornell.py (Mitsuba %s): float32 values exactly as Mitsuba holds" % mi.__version__,
        "# them. The peer benchmark (benches/peers/race.py) renders this file with radiant and",
        "# the same scene with Mitsuba. Units: Mitsuba's (the box spans [-1, 1]).",
        "",
    ]
    sensor = scene.sensors()[0]
    m = np.array(sensor.world_transform().matrix, dtype=np.float64)
    pos, fwd, up = m[:3, 3], m[:3, 2], m[:3, 1]
    params = mi.traverse(sensor)
    size = params["film.size"]
    assert size[0] == size[1], "a square film: Mitsuba's fov is then on both axes"
    lines += [
        "[camera]",
        "position = " + vec(pos),
        "look_at = " + vec(pos + fwd),
        "up = " + vec(up),
        "fov_y = " + f32(params["x_fov"]),
        "",
        "[render]",
        "resolution = [%d, %d]" % (size[0], size[1]),
        "spp = 64",
        "max_depth = 0",
        "seed = 0",
        "",
    ]
    materials, shapes = {}, []
    for sh in scene.shapes():
        p = mi.traverse(sh)
        name = sh.bsdf().id() or "bsdf"
        kd = np.array(p["bsdf.reflectance.value"]).ravel()
        emission = None
        if sh.emitter() is not None:
            emission = np.array(p["emitter.radiance.value"]).ravel()
            name = sh.id() or "light"
        # Mitsuba's diffuse reflects on its front only; `twosided` marks both sides.
        two_sided = bool(mi.has_flag(sh.bsdf().flags(), mi.BSDFFlags.BackSide))
        materials[name] = (kd, emission, two_sided)
        v = np.array(sh.vertex_positions_buffer(), dtype=np.float32).reshape(-1, 3)
        f = np.array(sh.faces_buffer()).reshape(-1, 3)
        shapes.append((sh.id() or name, name, v, f))
    for name, (kd, emission, two_sided) in sorted(materials.items()):
        lines += ["[materials.%s]" % name, 'type = "lambert"', "kd = " + vec(kd)]
        if emission is not None:
            lines.append("emission = " + vec(emission))
        if not two_sided:
            lines.append("two_sided = false")
        lines.append("")
    for sid, mat, v, f in shapes:
        quads, tris = quads_of(f.tolist())
        for kind, polys in (("quads", quads), ("triangles", tris)):
            for k, poly in enumerate(polys):
                lines += [
                    "[[%s]]" % kind,
                    'name = "%s-%d"' % (sid, k),
                    'material = "%s"' % mat,
                    "vertices = [" + ", ".join(vec(v[i]) for i in poly) + "]",
                    "",
                ]
    with open(out, "w") as fh:
        fh.write("\n".join(lines))
    print("wrote %s: %d materials, %d shapes" % (out, len(materials), len(shapes)))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "scenes/mitsuba_cornell_box.toml")
