#!/usr/bin/env python3
"""Where each renderer's time goes, per sample, on one thread: radiant and Mitsuba 3 render
Mitsuba's Cornell box under `perf record`, and each profile's samples are split into Embree
(any libembree) and the rest (radiant's own code; Mitsuba's JIT kernels and libraries), in
nanoseconds per camera sample. Both trace with Embree 3, so the split says how much of the
race is tracing and how much shading (docs/performance.md, "Where Mitsuba's time goes").

    benches/peers/profile.py [--radiant BIN] [--spp 64] [--flags="--adaptive --no-robust"] \
        [--xml SCENE.xml]

radiant's rest is then split by stage (what its functions do: STAGES), in ns a sample.

With --xml both renderers read that Mitsuba scene file (as race.py's --xml), e.g. the
81,920-triangle mesh of benches/peers/mesh_scene.py.

Run it with the peers' venv (benches/peers/run sets it up: target/peers/venv/bin/python);
it needs perf (Debian's linux-perf). Not part of CI. Mitsuba's profile covers its timed
render alone (perf's control FIFO starts and stops it around the call, after a warm-up
render has compiled the kernels); radiant's covers the whole process, whose loading and
writing take milliseconds. The split is by shared object, so radiant's user-geometry
callbacks (the quads of the robust default, without --no-robust) count as its rest, not as
Embree: they are radiant's code, run from inside Embree's traversal.
"""

import argparse
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile

RATE = re.compile(r"at (\d+)x(\d+), (\d+) spp in ([0-9.]+) s \(")

MITSUBA = r"""
import os, sys, time
sys.argv = [sys.argv[0]]
sys.path.insert(0, os.environ["PEERS"])
import race, mitsuba as mi, drjit as dr
race.XML = os.environ.get("XML") or None
dr.set_thread_count(1)
scene = race.mitsuba_scene("multijitter", 5)
spp = int(os.environ["SPP"])
mi.render(scene, spp=16, seed=0)  # compiles the kernels, outside the profile
ctl, ack = open(os.environ["CTL"], "w"), open(os.environ["ACK"])
ctl.write("enable\n"); ctl.flush(); ack.readline()
t = time.perf_counter()
dr.eval(mi.render(scene, spp=spp, seed=1))
secs = time.perf_counter() - t
ctl.write("disable\n"); ctl.flush(); ack.readline()
w, h = scene.sensors()[0].film().crop_size()
print("mitsuba %d %d %d %.6f" % (w, h, scene.sensors()[0].sampler().sample_count(), secs))
"""


def shares(data):
    """Percent of a profile's samples by shared object: (Embree's, everyone's)."""
    out = subprocess.run(["perf", "report", "-i", data, "--no-children", "--sort", "dso", "--stdio"],
                         capture_output=True, text=True, check=True).stdout
    embree = total = 0.0
    for line in out.splitlines():
        m = re.match(r"\s+([0-9.]+)%\s+(\S+)", line)
        if m:
            total += float(m.group(1))
            if m.group(2).startswith("libembree"):
                embree += float(m.group(1))
    return embree, total


# radiant's rest by what its functions do (first match wins). Inlining moves time between
# neighbours (a stage's SIMD helpers into the stage), so the split is by function as the
# compiler left them: the stages' own names, then the helpers they call.
STAGES = [
    # The robust default's quads: radiant's test, run from inside Embree's traversal.
    ("quad and triangle tests (Embree's callbacks)", r"embree::user|geometry::quad|geometry::triangle"),
    ("rays to and from Embree", r"accel::embree|trace_bounces|trace_shadows"),
    ("numbers (Sobol, roulette)", r"radiant::sampler|radiant::rng|rand_mt|sobol_burley"),
    # A plain scene's vertices in one pass (arrival, light sample and bounce together).
    ("fused turns (arrivals, light samples, bounces)", r"fused_turn"),
    ("light samples", r"light_samples|light_sample|radiant::light::"),
    ("bounces", r"bounces|lambert_samples|continue_path|sample_bounce|radiant::bsdf"),
    ("arrivals (emission, vertices)", r"arrive|PathTracer::shading|lobes"),
    ("camera, film, tiles", r"render_shaded|radiant::film|radiant::camera|rayon"),
    ("adaptive sampling", r"render::adaptive|render::add_moments"),
]


# Generic code (Vec growth, iterator adapters, array maps) carries no stage's name once
# monomorphised; with libc and the kernel it is left unattributed.
OTHER = "other (generic Vec/iterator code, libc, kernel)"


def stages(data):
    """Percent of a profile's samples in each of STAGES, outside Embree (of all of them)."""
    out = subprocess.run(["perf", "report", "-i", data, "--no-children", "--sort", "dso,symbol", "--stdio"],
                         capture_output=True, text=True, check=True).stdout
    split = {name: 0.0 for name, _ in STAGES}
    split[OTHER] = 0.0
    for line in out.splitlines():
        m = re.match(r"\s+([0-9.]+)%\s+(\S+)\s+\[.\]\s+(.*)", line) or re.match(r"\s+([0-9.]+)%\s+(\S+)\s+(.*)", line)
        if not m or m.group(2).startswith("libembree"):
            continue
        pct, sym = float(m.group(1)), m.group(3)
        name = next((n for n, pat in STAGES if re.search(pat, sym)), OTHER)
        split[name] += pct
    return split


def report(name, samples, secs, data):
    """Prints and returns (Embree's, the rest's) ns a sample, and the profile's total percent."""
    embree, total = shares(data)
    ns = secs / samples * 1e9
    e = ns * embree / total
    print("%-8s %7.3f s for %d samples: %6.1f ns a sample, Embree %5.1f ns (%4.1f%%), the rest %5.1f ns"
          % (name, secs, samples, ns, e, 100 * embree / total, ns - e))
    return e, ns - e, total


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--radiant", default="target/release/radiant")
    ap.add_argument("--scene", default="scenes/mitsuba_cornell_box.toml")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--flags", default="--adaptive --no-robust", help="radiant's render flags, as one argument: --flags=\"--adaptive\"")
    ap.add_argument("--xml", help="a Mitsuba XML scene both renderers read (instead of the dict and --scene)")
    args = ap.parse_args()
    if args.xml:
        args.scene = args.xml = os.path.abspath(args.xml)
    if shutil.which("perf") is None:
        sys.exit("profile.py: perf is not installed (apt-get install linux-perf)")
    tmp = tempfile.mkdtemp(prefix="radiant-profile-")
    here = os.path.dirname(os.path.abspath(__file__))

    ctl, ack = os.path.join(tmp, "ctl"), os.path.join(tmp, "ack")
    os.mkfifo(ctl)
    os.mkfifo(ack)
    env = dict(os.environ, PEERS=here, SPP=str(args.spp), CTL=ctl, ACK=ack, XML=args.xml or "")
    mdata = os.path.join(tmp, "mitsuba.data")
    p = subprocess.run(["perf", "record", "-q", "-D", "-1", "--control", "fifo:%s,%s" % (ctl, ack),
                        "-o", mdata, sys.executable, "-c", MITSUBA],
                       env=env, capture_output=True, text=True)
    # Mitsuba's log (a rounded sample count, say) shares stdout and ends in a colour reset
    # just before our line: search for it rather than match a line's start.
    found = re.search(r"mitsuba (\d+) (\d+) (\d+) ([0-9.]+)", p.stdout)
    if p.returncode != 0 or found is None:
        sys.exit("profile.py: the Mitsuba render failed:\n%s%s" % (p.stdout, p.stderr))
    w, h, spp, secs = found.groups()
    m = report("mitsuba", int(w) * int(h) * int(spp), float(secs), mdata)[:2]

    rdata = os.path.join(tmp, "radiant.data")
    cmd = [args.radiant, "render", args.scene, "--resolution", "%sx%s" % (w, h), "--spp", str(args.spp),
           "--threads", "1", "--checkpoint", "0", "-o", os.path.join(tmp, "r.exr")] + shlex.split(args.flags)
    p = subprocess.run(["perf", "record", "-q", "-o", rdata] + cmd, capture_output=True, text=True)
    rate = RATE.search(p.stderr)
    if p.returncode != 0 or rate is None:
        sys.exit("profile.py: the radiant render failed:\n%s" % p.stderr)
    rw, rh, rspp, rsecs = rate.groups()
    *r, total = report("radiant", int(rw) * int(rh) * int(rspp), float(rsecs), rdata)
    print("radiant / mitsuba: Embree %.2f, the rest %.2f, all %.2f (one run each, 1 thread)"
          % (r[0] / m[0], r[1] / m[1], sum(r) / sum(m)))
    # radiant's rest by stage (Mitsuba's JIT kernels have no symbols to split by).
    ns = sum(r)
    split = stages(rdata)
    print("radiant's rest by stage, ns a sample:")
    for name, pct in split.items():
        print("  %-50s %6.1f" % (name, ns * pct / total))
    shutil.rmtree(tmp)


if __name__ == "__main__":
    main()
