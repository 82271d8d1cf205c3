"""The peer race: radiant against Mitsuba 3 (`llvm_ad_rgb`) on Mitsuba's own Cornell box, at
equal error, in one run on one machine. See docs/performance.md; run through benches/peers/run.

Mitsuba renders `mi.cornell_box()` with a box pixel filter and unbounded depth; radiant
renders scenes/mitsuba_cornell_box.toml (written from the same loaded scene). The reference
is Mitsuba (independent sampler) at --ref-spp, in two halves whose difference estimates its
own error. Then rounds alternate every configuration (each round starting one later);
Mitsuba is timed from `mi.render` (after one warm-up render of each configuration: its JIT
compiles once) and radiant by the render time it reports: both after the scene is loaded and
its BVH built, neither writing files. race.csv also holds radiant's whole process
(`wall_seconds`: start, loading, BVH, EXR and PNG), and the summary prints its samples/s.
Writes race.csv, race.png and prints medians and time-to-relMSE-1e-4.

With --xml SCENE.xml both renderers read that Mitsuba scene file instead (radiant reads the
subset it renders exactly, README "Mitsuba 3 scene files"); each configuration's sampler and
roulette depth are written into Mitsuba's copy of it.
"""
import argparse
import csv
import os
import re
import statistics
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import numpy as np

# The paired statistics of benches/ab.py: a distribution-free 95% interval for a median ratio,
# and the sign test against "no difference".
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from ab import median_interval, sign_test  # noqa: E402

if "DRJIT_LIBLLVM_PATH" not in os.environ:
    for p in ("/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1", "/usr/lib/llvm-19/lib/libLLVM.so.1"):
        if os.path.exists(p):
            os.environ["DRJIT_LIBLLVM_PATH"] = p
            break
import mitsuba as mi  # noqa: E402

mi.set_variant("llvm_ad_rgb")


def rel_mse(x, r):
    return float(np.mean((x - r) ** 2 / (r * r + 0.01)))


XML = None  # --xml: the Mitsuba scene file both renderers read


def mitsuba_xml_scene(sampler, rr_depth):
    """XML's scene with this sampler type and roulette depth (sample counts come from render)."""
    root = ET.parse(XML).getroot()
    sensor = root.find("sensor")
    smp = sensor.find("sampler")
    if smp is None:
        smp = ET.SubElement(sensor, "sampler")
        ET.SubElement(smp, "integer", name="sample_count", value="64")
    smp.set("type", sampler)
    integ = root.find("integrator")
    if integ is None:
        integ = ET.Element("integrator", type="path")
        root.insert(0, integ)
    for e in integ.findall("integer[@name='rr_depth']"):
        integ.remove(e)
    ET.SubElement(integ, "integer", name="rr_depth", value=str(rr_depth))
    # Meshes are named relative to the file.
    resolver = mi.file_resolver() if hasattr(mi, "file_resolver") else mi.Thread.thread().file_resolver()
    resolver.prepend(os.path.dirname(os.path.abspath(XML)))
    return mi.load_string(ET.tostring(root, encoding="unicode"))


def mitsuba_scene(sampler, rr_depth):
    if XML:
        return mitsuba_xml_scene(sampler, rr_depth)
    d = mi.cornell_box()
    d["sensor"]["film"]["rfilter"] = {"type": "box"}
    d["sensor"]["sampler"] = {"type": sampler, "sample_count": 64}
    d["integrator"] = {"type": "path", "max_depth": -1, "rr_depth": rr_depth}
    return mi.load_dict(d)


def mitsuba_render(scene, spp, seed):
    """The image, the seconds, and the samples per pixel Mitsuba took: multijitter rounds a
    count up to a product of two near-equal factors (128 becomes 132)."""
    t = time.perf_counter()
    img = np.array(mi.render(scene, spp=spp, seed=seed), dtype=np.float64)
    secs = time.perf_counter() - t
    return img, secs, scene.sensors()[0].sampler().sample_count()


def read_rgb(path):
    return np.array(dict(mi.Bitmap(path).split())["<root>"], dtype=np.float64)


def radiant_render(exe, scene, sampler, rr_depth, spp, seed, tmp, integrator):
    out = os.path.join(tmp, "radiant.exr")
    # Modifiers after the sampler's name: "sobol+adaptive" adds --adaptive (--spp the mean),
    # "+norobust" adds --no-robust (Embree without RTC_SCENE_FLAG_ROBUST, as Mitsuba runs it).
    sampler, *mods = sampler.split("+")
    flags = {"adaptive": "--adaptive", "norobust": "--no-robust"}
    unknown = [m for m in mods if m not in flags]
    if unknown:
        sys.exit("race.py: unknown radiant sampler modifier %s (known: %s)" % (unknown, ", ".join(flags)))
    cmd = [exe, "render", scene, "--spp", str(spp), "--seed", str(seed), "--sampler", sampler,
           "--rr-depth", str(rr_depth), "--integrator", integrator, "--checkpoint", "0", "-o", out,
           "--png", os.path.join(tmp, "radiant.png")] + [flags[m] for m in mods]
    t = time.perf_counter()
    p = subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t
    # "rendered ... N spp in S s (...)": the render alone, as mi.render is timed.
    m = re.search(r" spp in ([0-9.]+) s \(", p.stderr)
    if not m:
        sys.exit("radiant printed no render time: %s" % p.stderr)
    return read_rgb(out), float(m.group(1)), wall


def reference(path, spp, passes):
    """Mitsuba, independent sampler, box filter: the mean of `passes` renders, and the
    relMSE of that mean against the truth estimated from its two halves."""
    if os.path.exists(path) and os.path.exists(path + ".noise"):
        return read_rgb(path), float(open(path + ".noise").read())
    scene = mitsuba_scene("independent", 5)
    per = spp // passes
    imgs = []
    for k in range(passes):
        imgs.append(mitsuba_render(scene, per, 10_000 + k)[0])
        print("reference pass %d/%d" % (k + 1, passes), file=sys.stderr, flush=True)
    half = passes // 2
    a, b = np.mean(imgs[:half], axis=0), np.mean(imgs[half:], axis=0)
    ref = (a + b) / 2
    # Each half's error e has E[(a-b)^2] = 2e^2; the mean of the halves has e^2/2.
    noise = float(np.mean((a - b) ** 2 / (ref * ref + 0.01))) / 4
    mi.Bitmap(ref.astype(np.float32)).write(path)
    open(path + ".noise", "w").write(repr(noise))
    return ref, noise


def host_line(radiant):
    """What the race ran on: the CPU, its widest vector ISA, and what radiant's Embree selected
    (the renderers' ratios turn on it: Mitsuba's LLVM backend runs 16 lanes with AVX-512)."""
    model, flags = "unknown CPU", set()
    try:
        for line in open("/proc/cpuinfo"):
            key, _, value = line.partition(":")
            if key.strip() == "model name":
                model = value.strip()
            elif key.strip() == "flags":
                flags = set(value.split())
            if flags and model != "unknown CPU":
                break
    except OSError:
        pass
    isa = "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "neither AVX2 nor AVX-512"
    info = subprocess.run([radiant, "info"], capture_output=True, text=True).stdout
    embree = next((l.split(":", 1)[1].strip() for l in info.splitlines() if l.startswith("embree:")), "no Embree")
    return "host: %s, %s, %d threads; radiant's Embree %s" % (model, isa, os.cpu_count() or 0, embree)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--radiant", default="target/release/radiant")
    ap.add_argument("--scene", default="scenes/mitsuba_cornell_box.toml")
    ap.add_argument("--xml", help="a Mitsuba XML scene both renderers read (instead of the dict and --scene)")
    ap.add_argument("--out", default="target/peers/race")
    ap.add_argument("--ref-spp", type=int, default=8192)
    ap.add_argument("--spp", default="64,256,1024")
    ap.add_argument("--alt-spp", type=int, default=256, help="spp of the other-roulette configurations")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--configs", help="renderer:sampler:rr_depth,... at --spp only (default: the full set); "
                    "renderers mitsuba, radiant (its default wavefront integrator) and radiant-scalar; "
                    "radiant sampler modifiers: sobol+adaptive adds --adaptive, +norobust --no-robust")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    spps = [int(s) for s in args.spp.split(",")]
    global XML
    ref_name = "reference.exr"
    if args.xml:
        XML, args.scene = args.xml, args.xml
        ref_name = "reference-%s-%d.exr" % (os.path.splitext(os.path.basename(args.xml))[0], args.ref_spp)

    print(host_line(args.radiant))
    ref, ref_noise = reference(os.path.join(args.out, ref_name), args.ref_spp, 16)
    print("reference: Mitsuba independent, %d spp, own relMSE %.2e (from its halves)" % (args.ref_spp, ref_noise))

    # (renderer, sampler, roulette depth, sample counts): each renderer at its own default
    # roulette and at the other's (Mitsuba rr_depth 5 with q capped at 0.95; radiant 3).
    configs = []
    for s in ("independent", "stratified", "multijitter"):
        configs.append(("mitsuba", s, 5, tuple(spps)))
        configs.append(("mitsuba", s, 3, (args.alt_spp,)))
    for s in ("sobol", "independent"):
        configs.append(("radiant", s, 3, tuple(spps)))
        configs.append(("radiant", s, 5, tuple(spps)))
    configs.append(("radiant", "sobol", 8, (args.alt_spp,)))
    if args.configs:
        configs = [(r, s, int(d), tuple(spps)) for r, s, d in (c.split(":") for c in args.configs.split(","))]

    scenes = {}
    for c in configs:
        if c[0] == "mitsuba":
            scenes[c] = mitsuba_scene(c[1], c[2])
            mitsuba_render(scenes[c], 16, 1)  # warm-up: the JIT compiles this configuration's kernels
    rows = []
    tmp = args.out
    for rnd in range(args.rounds):
        # Each round starts one configuration later, so no configuration always runs right
        # after the same other one (a shared, noisy host; the medians are over rounds).
        k = rnd % len(configs)
        for c in configs[k:] + configs[:k]:
            for spp in c[3]:
                seed = 1 + rnd
                # `taken`: the samples per pixel the render really took, for its rate (its
                # relMSE is that of those samples, and its time to 1e-4 follows from both).
                if c[0] == "mitsuba":
                    img, secs, taken = mitsuba_render(scenes[c], spp, seed)
                    wall = secs
                else:
                    # "radiant" is its default (wavefront) integrator, "radiant-scalar" the other.
                    integrator = "scalar" if c[0] == "radiant-scalar" else "wavefront"
                    img, secs, wall = radiant_render(args.radiant, args.scene, c[1], c[2], spp, seed, tmp, integrator)
                    taken = spp
                e = rel_mse(img, ref)
                rows.append(dict(renderer=c[0], sampler=c[1], rr_depth=c[2], spp=spp, spp_taken=taken, round=rnd,
                                 seconds=secs, wall_seconds=wall,
                                 wall_samples_per_s=ref.shape[0] * ref.shape[1] * taken / wall,
                                 samples_per_s=ref.shape[0] * ref.shape[1] * taken / secs, relmse=e,
                                 relmse_net=e - ref_noise, mean_r=img[..., 0].mean(), mean_g=img[..., 1].mean(),
                                 mean_b=img[..., 2].mean()))
                print("round %d %-8s %-12s rr %d spp %5d: %7.2f s, %.3f M samples/s, relMSE %.3e" % (
                    rnd, c[0], c[1], c[2], spp, secs, rows[-1]["samples_per_s"] / 1e6, e), file=sys.stderr, flush=True)
    with open(os.path.join(args.out, "race.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(rows)

    # Medians over rounds; seconds to relMSE 1e-4 from the largest spp's medians
    # (relMSE x seconds is constant for an unbiased renderer past the first few samples),
    # with the reference's own error taken out.
    print("\nreference mean RGB %s" % np.round(ref.reshape(-1, 3).mean(axis=0), 5))
    print("%-8s %-12s %3s %6s %9s %12s %11s %11s %10s %9s" % (
        "renderer", "sampler", "rr", "spp", "seconds", "M samples/s", "relMSE", "relMSE-ref", "s to 1e-4", "wall M/s"))
    summary = {}
    for c in configs:
        for spp in c[3]:
            rs = [r for r in rows if (r["renderer"], r["sampler"], r["rr_depth"], r["spp"]) == (c[0], c[1], c[2], spp)]
            t = statistics.median(r["seconds"] for r in rs)
            e = statistics.median(r["relmse"] for r in rs)
            en = statistics.median(r["relmse_net"] for r in rs)
            rate = statistics.median(r["samples_per_s"] for r in rs)
            wall_rate = statistics.median(r["wall_samples_per_s"] for r in rs)
            t4 = t * en / 1e-4
            summary[(c[0], c[1], c[2], spp)] = (t, e, en, rate, t4)
            print("%-8s %-12s %3d %6d %9.2f %12.3f %11.3e %11.3e %10.1f %9.3f" % (
                c[0], c[1], c[2], spp, t, rate / 1e6, e, en, t4, wall_rate / 1e6))
    top = max(spps)
    best = {}
    for (ren, s, rr, spp), v in summary.items():
        if spp == top and (ren not in best or v[4] < best[ren][1][4]):
            best[ren] = ((s, rr), v)
    if "radiant" in best and "mitsuba" in best:
        (rs, rv), (ms, mv) = best["radiant"], best["mitsuba"]
        print("\nbest at %d spp: radiant %s rr %d %.1f s to 1e-4, Mitsuba %s rr %d %.1f s: Mitsuba/radiant time ratio %.2f" % (
            top, rs[0], rs[1], rv[4], ms[0], ms[1], mv[4], mv[4] / rv[4]))
    # Per-round ratios between configurations run in the same round: the host's drift between
    # rounds cancels in them, as it does not in ratios of medians. Samples/s, then the time to
    # relMSE 1e-4 (each render's seconds x its relMSE net of the reference's, / 1e-4), whose
    # ratio is the one users wait for.
    def keyed(f):
        return {(r["renderer"], r["sampler"], r["rr_depth"], r["round"]): f(r) for r in rows if r["spp"] == top}

    measures = [("samples/s", keyed(lambda r: r["samples_per_s"])),
                ("time to 1e-4", keyed(lambda r: r["seconds"] * r["relmse_net"] / 1e-4))]
    for name, value in measures:
        print("\npaired %s ratios at %d spp (median over rounds, then each round's):" % (name, top))
        for a in configs:
            for b in configs:
                # radiant's configurations against Mitsuba's and against radiant-scalar's.
                wanted = a[0] != "mitsuba" and b[0] in ("mitsuba", "radiant-scalar") and a != b
                if not wanted or top not in a[3] or top not in b[3]:
                    continue
                ratios = [value[(a[0], a[1], a[2], k)] / value[(b[0], b[1], b[2], k)] for k in range(args.rounds)
                          if (a[0], a[1], a[2], k) in value and (b[0], b[1], b[2], k) in value]
                if ratios:
                    ci = median_interval(ratios)
                    ci_text = "95%% interval %.3f to %.3f, " % ci if ci else ""
                    print("  %s %s rr %d / %s %s rr %d: %.3f (%ssign test p = %.2g)  %s" % (
                        a[0], a[1], a[2], b[0], b[1], b[2], statistics.median(ratios), ci_text, sign_test(ratios),
                        [round(x, 3) for x in ratios]))
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(7, 5))
        for c in configs:
            # One point per sample count (a single spp is a single point, not a line).
            pts = [summary[(c[0], c[1], c[2], spp)] for spp in c[3]]
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "s--" if c[0] == "mitsuba" else "o-",
                    label="%s %s (rr %d)" % c[:3])
        ax.axhline(1e-4, color="grey", lw=0.5)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("seconds (2 threads)")
        ax.set_ylabel("relMSE against the Mitsuba reference")
        ax.set_title(os.path.basename(args.xml) if args.xml else "Mitsuba's Cornell box, 256x256, box filter")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(args.out, "race.png"), dpi=100)
    except ImportError:
        print("(matplotlib missing: no chart)", file=sys.stderr)


if __name__ == "__main__":
    main()
