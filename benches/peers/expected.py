"""Does radiant's expected image equal Mitsuba's? The race (race.py) measures error against a
Mitsuba reference, so any difference between what the two renderers converge to shows up
there as an error floor that no sample count removes. This renders K independent images with
each renderer (independent samplers, different seeds), and compares their means pixel by
pixel against the noise estimated from the K images themselves:

  excess = mean_pixels[((r - m)^2 - (var_r + var_m)/K) / (ref^2 + 0.01)]

(the race's relMSE weighting), which is zero in expectation when both converge to the same
image; where the excess lives (the pixels of steepest gradient, i.e. edges, or everywhere);
the image means; and a z-map (`expected-z.png`). Run through benches/peers/run's environment:

    target/peers/venv/bin/python benches/peers/expected.py [--k 8] [--spp 1024] [--res 128]

Renders are cached in --out as .npy files, so a second run with a changed radiant only
renders radiant (delete radiant-*.npy).
"""
import argparse
import glob
import os
import subprocess
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import race  # noqa: E402  (sets up Mitsuba's variant and DRJIT_LIBLLVM_PATH)

mi = race.mi


def mitsuba(out, k, spp, res):
    path = os.path.join(out, "mitsuba-%d-%d-%d.npy" % (res, spp, k))
    if not os.path.exists(path):
        d = mi.cornell_box()
        d["sensor"]["film"]["rfilter"] = {"type": "box"}
        d["sensor"]["film"]["width"] = d["sensor"]["film"]["height"] = res
        d["sensor"]["sampler"] = {"type": "independent", "sample_count": 64}
        d["integrator"] = {"type": "path", "max_depth": -1, "rr_depth": 5}
        img = np.array(mi.render(mi.load_dict(d), spp=spp, seed=5000 + k), dtype=np.float64)
        np.save(path, img)
    return np.load(path)


def radiant(out, k, spp, res, exe, scene):
    path = os.path.join(out, "radiant-%d-%d-%d.npy" % (res, spp, k))
    if not os.path.exists(path):
        exr = os.path.join(out, "radiant.exr")
        cmd = [exe, "render", scene, "--resolution", "%dx%d" % (res, res), "--spp", str(spp),
               "--seed", str(7000 + k), "--sampler", "independent", "--rr-depth", "5",
               "--checkpoint", "0", "-o", exr, "--png", os.path.join(out, "radiant.png")]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        np.save(path, race.read_rgb(exr))
    return np.load(path)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--radiant", default="target/release/radiant")
    ap.add_argument("--scene", default="scenes/mitsuba_cornell_box.toml")
    ap.add_argument("--out", default="target/peers/expected")
    ap.add_argument("--k", type=int, default=8, help="renders per renderer")
    ap.add_argument("--spp", type=int, default=1024, help="samples per render")
    ap.add_argument("--res", type=int, default=128)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    M = np.array([mitsuba(a.out, k, a.spp, a.res) for k in range(a.k)])
    R = np.array([radiant(a.out, k, a.spp, a.res, a.radiant, a.scene) for k in range(a.k)])
    m, r = M.mean(0), R.mean(0)
    var = M.var(0, ddof=1) / a.k + R.var(0, ddof=1) / a.k
    ref = (m + r) / 2
    w = 1 / (ref * ref + 0.01)
    d2 = ((r - m) ** 2 * w).mean(2)
    noise = (var * w).mean(2)
    print("%d x %d spp each, %dx%d: relMSE between the means %.3e, expected from their noise %.3e, excess %.3e"
          % (a.k, a.spp, a.res, a.res, d2.mean(), noise.mean(), d2.mean() - noise.mean()))
    # Where the excess lives: pixels ranked by the reference's relative gradient.
    lum = ref.mean(2)
    gy, gx = np.gradient(lum)
    order = np.argsort((np.hypot(gx, gy) / (lum + 0.05)).ravel())[::-1]
    n = lum.size
    for frac in (0.02, 0.1, 1.0):
        sel = order[: int(n * frac)]
        print("  steepest %3d%% of pixels: excess %.3e (their noise %.3e)"
              % (100 * frac, (d2.ravel()[sel] - noise.ravel()[sel]).sum() / n, noise.ravel()[sel].sum() / n))
    means = (M.mean((1, 2)), R.mean((1, 2)))
    se = np.sqrt(means[0].var(0, ddof=1) / a.k + means[1].var(0, ddof=1) / a.k)
    diff = means[1].mean(0) / means[0].mean(0) - 1
    print("  image mean, radiant / mitsuba - 1 (rgb): %s, standard error %s"
          % (np.array2string(diff, precision=6), np.array2string(se / means[0].mean(0), precision=6)))
    z = ((r - m) / np.sqrt(var + 1e-30)).mean(2)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(12, 5.5))
    ax[0].imshow(np.clip(m / (1 + m), 0, 1) ** (1 / 2.2))
    ax[0].set_title("Mitsuba, mean of %d x %d spp" % (a.k, a.spp))
    im = ax[1].imshow(z, cmap="RdBu", vmin=-4, vmax=4)
    ax[1].set_title("z of radiant - Mitsuba per pixel (blue: radiant brighter)")
    plt.colorbar(im, ax=ax[1])
    plt.tight_layout()
    plt.savefig(os.path.join(a.out, "expected-z.png"), dpi=80)
    print("  z-map: %s; |z| > 4 in %d of %d pixels" % (os.path.join(a.out, "expected-z.png"), (abs(z) > 4).sum(), n))


if __name__ == "__main__":
    main()
