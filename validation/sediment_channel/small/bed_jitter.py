"""Resting-bed jitter: kinetic energy (translation / rotation) and largest speeds against time of a settled periodic bed of 1400 grains (20 x 14 x 5 staggered layers on a wall). Usage: python validation/sediment_channel/small/bed_jitter.py D K DT E F [TANGENTIAL_MODEL], e.g. 5e-4 100 1.6e-5 0.01 0.6."""
import sys, numpy as np
sys.path.insert(0, "tests")
from conftest import make_model
from grainflow.dem.walls import PlaneWall
d = float(sys.argv[1]); k = float(sys.argv[2]); dt = float(sys.argv[3]); e = float(sys.argv[4])
f = float(sys.argv[5]); tang = sys.argv[6] if len(sys.argv) > 6 else "A-limited"
LX, LZ, H = 40 * d, 28 * d, 16 * d
nx, nz, ny = 20, 14, 5
sx, sz = LX / nx, LZ / nz
i, j, kk = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
pos = np.stack([(i + 0.5) * sx + 0.25 * sx * (j % 2), 0.6 * d + j * 1.2 * d, (kk + 0.5) * sz + 0.25 * sz * (j % 2)], -1).reshape(-1, 3)
rng = np.random.default_rng(1); pos[:, [0, 2]] += 0.05 * d * rng.standard_normal((len(pos), 2))
walls = [PlaneWall((0, 0, 0), (0, 1, 0)), PlaneWall((0, H, 0), (0, -1, 0))]
m = make_model(pos, radius=0.5 * d, density=2650.0, lower=(0, 0, 0), upper=(LX, H, LZ), periodic=(True, False, True),
               gravity=(0, -9.81 * (1 - 1 / 2.65), 0), walls=walls, stiffness=k, restitution=e, friction=f,
               tangential=tang, dt=dt)
p = m.particles
out = []
nstep = int(0.4 / dt)
for s in range(nstep):
    m.step()
    if s % int(0.02 / dt) == 0:
        v = p.velocity; w = p.angular_velocity
        ke_t = 0.5 * np.sum(p.mass * np.sum(v * v, 1)); ke_r = 0.5 * np.sum(p.inertia * np.sum(w * w, 1))
        out.append((s * dt, ke_t, ke_r, np.abs(v).max(), np.abs(w).max() * 0.5 * d))
for r in out[::2]:
    print("t %.2f KE_t %.2e KE_r %.2e vmax %.2e wr_max %.2e" % r)
