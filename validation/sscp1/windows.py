"""Sub-windows of an SSCP-I run's port pressure drop: mean +- standard error
(integral time scale), rms, for [t0, t1) windows given on the command line."""
import sys
import numpy as np
from grainflow.io.timeseries import read_timeseries
from grainflow.validation.statistics import mean_with_uncertainty
ts = read_timeseries(sys.argv[1] + "/timeseries.csv")
t = ts["time"]; dp = (ts["p_port1"] - ts["p_port2"]) / 1000.0
dt = float(np.median(np.diff(t)))
print(f"run {sys.argv[1]}: t = {t[0]:.3f} .. {t[-1]:.3f} s, sample {dt:.3g} s")
for spec in sys.argv[2:]:
    a, b = (float(v) for v in spec.split(":"))
    w = (t >= a) & (t < b if b > 0 else True)
    u = mean_with_uncertainty(dp[w], dt)
    end = t[w][-1] if b <= 0 else b
    print(f"  {a:.2f}-{end:.2f} s: {w.sum()} samples ({u['independent_samples']:.0f} "
          f"independent), mean {u['mean']:.3f} +- {u['standard_error_from_time_scale']:.3f} "
          f"kPa (batch +- {u['standard_error_batch_means']:.3f}), rms {u['std']:.3f}")
