#!/usr/bin/env python3
"""How much openSMILE's own eGeMAPS LLDs depend on the analysis rate: each 48 kHz WAV of the
shared data through openSMILE 2.6 at 48 kHz and again resampled to 16 kHz (scipy resample_poly),
Pearson r per column between the two (voiced frames only for the _nz columns).

usage: REFENV/bin/python tests/reference/opensmile_rate.py [DATA]   (DATA: GGFLOW_DATA, ../shared/data)
REFENV comes from `bash ../shared/reference/setup.sh REFENV`.
"""
import os, sys, glob
import numpy as np, soundfile as sf, opensmile
from scipy.signal import resample_poly

data = sys.argv[1] if len(sys.argv) > 1 else os.environ.get("GGFLOW_DATA", "../shared/data")
smile = opensmile.Smile(feature_set=opensmile.FeatureSet.eGeMAPSv02,
                        feature_level=opensmile.FeatureLevel.LowLevelDescriptors)
for path in sorted(glob.glob(f"{data}/**/*.wav", recursive=True)):
    x, sr = sf.read(path)
    if sr != 48000:
        continue
    if x.ndim > 1:
        x = x.mean(axis=1)
    native = smile.process_signal(x, sr)
    at16k = smile.process_signal(resample_poly(x, 1, 3), 16000)
    n = min(len(native), len(at16k))
    cells = []
    for c in native.columns:
        u, v = native[c].values[:n], at16k[c].values[:n]
        keep = (u != 0) & (v != 0) if c.endswith("nz") else np.ones(n, bool)
        r = np.corrcoef(u[keep], v[keep])[0, 1] if keep.sum() > 2 else float("nan")
        cells.append(f"{c.split('_sma')[0]}={r:.2f}")
    print(os.path.basename(path), " ".join(cells))
