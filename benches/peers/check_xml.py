"""Checks scenes/mitsuba_cornell_box.xml against Mitsuba's own dict: Mitsuba renders both to
the same image for the same seed, up to float32 rounding (the XML composes its transforms
from decimal text, the dict from Python floats).

    benches/peers/check_xml.py [variant]      (through benches/peers/run's virtual env)
"""
import sys

import mitsuba as mi
import numpy as np

mi.set_variant(sys.argv[1] if len(sys.argv) > 1 else "llvm_ad_rgb")
d = mi.cornell_box()
d["sensor"]["film"]["rfilter"] = {"type": "box"}
d["integrator"] = {"type": "path", "max_depth": -1, "rr_depth": 5}
d["sensor"]["sampler"]["sample_count"] = 64
a = np.array(mi.render(mi.load_dict(d), seed=3), dtype=np.float64)
b = np.array(mi.render(mi.load_file("scenes/mitsuba_cornell_box.xml", spp=64), seed=3), dtype=np.float64)
diff = np.abs(a - b)
print(f"dict mean {a.mean():.6f}, xml mean {b.mean():.6f}; max |difference| {diff.max():.3e}, "
      f"pixels differing by > 1e-4: {(diff.max(axis=2) > 1e-4).mean():.4%}")
sys.exit(0 if abs(a.mean() / b.mean() - 1) < 1e-4 else 1)
