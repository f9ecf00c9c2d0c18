"""Soft-sphere pair and wall force kernels, built once per choice of contact laws.

``build_force_kernels(normal, tangential, rolling)`` composes three pointwise laws from
``grainflow.physics.contact`` into loop kernels (no per-contact branching on the model):

* particle-particle forces over **half** neighbour rows (each pair once, in the row of its
  owner, ``numerics.neighbors``). The particle range is split into one chunk per
  thread; a chunk writes the sums of its own particles straight into the per-particle
  arrays and those of its pairs' partners in other chunks into its own ``spill[chunk]``
  buffer, which ``add_spill`` adds afterwards over the rows written (``band``; a narrow
  range, the particles being ordered by cell). No thread writes another's memory, and the
  result depends only on the chunk count (so a restart is exact with the same thread
  count; with two chunks it is the same bit for bit as summing full per-chunk buffers).
  Within a chunk the pass runs in blocks of ``BLOCK`` touching pairs: the row walk tests the
  pairs and gathers the touching ones' inputs into a flat buffer of constant stride, one
  loop computes their contacts (vectorised by LLVM where the laws allow: four pairs per
  AVX2 instruction), and the scatter adds the results in the order gathered, which is the
  order of a single pass over the rows: the same bits as computing each contact in the walk
  (``tests/unit/test_pair_kernel_blocks.py``); the pair kernel takes 8-12 % less time at
  one thread on the 100k bed, the whole step at two threads changes within the machine's
  drift (docs/performance.md);
* particle-wall forces over the wall list (wall effective mass = particle mass).

Skipped tests (exact). Every particle carries a path length ``s_i`` [m], the sum of its
step lengths ``|v_i| dt`` (plus the round-off bound of the position update; the drift adds
them), which bounds how far it can have moved since any earlier time. Two spheres found
apart by a gap ``g = |x_j - x_i| - r_i - r_j > 0`` when their path lengths summed to
``S_0`` cannot touch while ``s_i + s_j < S_0 + g``, and a sphere a gap ``g`` from its
nearest (static) wall not while ``s_i < s_i,0 + g``. The kernels store these thresholds
(``retest`` per neighbour-row entry, carried with the pair across list rebuilds like its
spring; ``wall_retest`` per particle), less a round-off margin (``retest_threshold``), and
skip the distance test until the path lengths reach them. A skipped test would have found
no contact and left the pair's zero spring unchanged, so the forces are bit-for-bit those
of testing every pair at every step. In the bubbling bed most particles are in flight and
slow against the fastest, and most tests are skipped. A threshold of zero means "test
now" (new pairs; every pair after a restart).

Geometry (particle i, partner j, n the unit vector from i to j, delta the overlap)::

    lever arms   l_i = r_i - delta/2,  l_j = r_j - delta/2     (l_i + l_j = |x_j - x_i|)
    v_c = v_i - v_j + (l_i w_i + l_j w_j) x n,  v_n = v_c . n,  v_t = v_c - v_n n
    F_i = -F_n n + F_t = -F_j
    T_i = l_i n x F_t + M_roll,   T_j = l_j n x F_t - M_roll

With these lever arms the pair forces conserve linear and angular momentum exactly.

Pair parameter table ``table[mi, mj, :]`` columns are named by the ``P_*`` constants.
Wall geometry rows: plane ``(px, py, pz, nx, ny, nz)`` with n pointing into the domain;
outside box ``(lo_x, lo_y, lo_z, hi_x, hi_y, hi_z)``.
Spill buffer columns: force (0-2), torque (3-5), contact count (6), deepest overlap (7).
"""

import hashlib
import importlib.util
import os
import sys
import tempfile
from pathlib import Path

from numba import njit, prange

from grainflow.numerics.compile import parallel_and_serial

P_NORMAL_STIFFNESS = 0
P_TANGENTIAL_STIFFNESS = 1
P_DAMPING_FACTOR = 2
P_FRICTION = 3
P_ROLLING_FRICTION = 4
P_EFFECTIVE_YOUNGS = 5
P_EFFECTIVE_SHEAR = 6
P_RESTITUTION = 7
P_TANGENTIAL_RESTITUTION = 8
P_TANGENTIAL_DAMPING = 9
#: damping factor of the normal law with the force clipped at zero (``clip_normal_force``;
#: alpha = 2 zeta, zeta of ``damping_ratio_for_clipped_restitution``), filled by DEMModel
P_CLIPPED_DAMPING = 10
N_PAIR_PARAMETERS = 11

#: relative round-off margin of the skipped-test thresholds (``retest_threshold``)
RETEST_MARGIN = 1e-12
WALL_PLANE = 0
WALL_BOX_OUTSIDE = 1

BUFFER_COLUMNS = 8

_KERNELS = {}


@njit(cache=True, inline="always")
def retest_threshold(path, gap, length):
    """Path length [m] below which a contact a ``gap`` [m] apart cannot close (module
    docstring, skipped tests): ``path + gap`` less ``RETEST_MARGIN (path + gap + length)``
    for the round-off of the sums (``length``: the contact's size scale, r_i + r_j or r_i).
    A gap within the margin, or a contact (gap <= 0), gives a threshold at or below
    ``path``: test again at the next step."""
    return path + gap - RETEST_MARGIN * (path + abs(gap) + length)


def _add_spill(spill, band, force, torque, max_overlap, contact_count):
    """Add the chunks' sums for other chunks' particles (``spill[c]``, rows
    ``band[c, 0]:band[c, 1]``) to the per-particle force, torque, contact count and deepest
    overlap, chunk by chunk (a fixed order), and zero those rows again."""
    for c in range(spill.shape[0]):
        buf = spill[c]
        for i in prange(band[c, 0], band[c, 1]):
            for d in range(3):
                force[i, d] += buf[i, d]
                torque[i, d] += buf[i, 3 + d]
            contact_count[i] += int(buf[i, 6])
            max_overlap[i] = max(max_overlap[i], buf[i, 7])
            for col in range(BUFFER_COLUMNS):
                buf[i, col] = 0.0


add_spill, add_spill_serial = parallel_and_serial(_add_spill, cache=True)


#: source files whose change must invalidate the cached kernels
_KERNEL_SOURCES = ("dem/_force_kernels_template.py", "dem/soft_sphere.py",
                   "numerics/neighbors.py", "numerics/compile.py", "physics/contact/normal.py",
                   "physics/contact/tangential.py", "physics/contact/rolling.py")
_LAWS_BEGIN = "# --- laws: begin ---"
_LAWS_END = "# --- laws: end ---"


def kernel_cache_directory():
    """Where generated kernel modules and their Numba caches live.

    ``$GRAINFLOW_CACHE_DIR``, else ``$XDG_CACHE_HOME/grainflow/kernels``, else
    ``~/.cache/grainflow/kernels``.
    """
    root = os.environ.get("GRAINFLOW_CACHE_DIR")
    if root:
        return Path(root)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "grainflow" / "kernels"


def _law_import(law, alias):
    func = getattr(law, "py_func", law)
    return f"from {func.__module__} import {func.__name__} as {alias}"


def _kernel_module_source(normal_law, tangential_law, rolling_law, fastmath,
                          clip_normal=False):
    package = Path(__file__).resolve().parents[1]
    template = (package / _KERNEL_SOURCES[0]).read_text()
    begin = template.index(_LAWS_BEGIN)
    end = template.index(_LAWS_END)
    laws = "\n".join([_LAWS_BEGIN, _law_import(normal_law, "normal_law"),
                      _law_import(tangential_law, "tangential_law"),
                      _law_import(rolling_law, "rolling_law"), "",
                      f"FASTMATH = {bool(fastmath)}", "CACHE = True",
                      f"CLIP_NORMAL = {bool(clip_normal)}", ""])
    source = template[:begin] + laws + template[end:]
    digest = hashlib.sha256(source.encode())
    for name in _KERNEL_SOURCES:
        digest.update((package / name).read_bytes())
    return source, digest.hexdigest()[:16]


def _import_generated(path, module_name):
    """Import a generated module under ``module_name``, registered in ``sys.modules``.

    Numba pickles the defining module's name with cached code and imports it by that name
    when a later process loads the cache, so the module must be registered.
    """
    if module_name in sys.modules:
        return sys.modules[module_name]
    spec = importlib.util.spec_from_file_location(module_name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[module_name]
        raise
    return module


def build_force_kernels(normal_law, tangential_law, rolling_law, fastmath=False,
                        clip_normal=False):
    """Return ``{"parallel": (pair, wall), "serial": (pair, wall), "contact": contact}``
    (cached; ``contact`` the kernels' pointwise contact function).

    ``clip_normal=True`` clips the normal force (spring and dashpot) at zero, so that it
    never pulls at the end of a damped contact and the friction bound and rolling torque
    take the clipped force; the default keeps the law's force as it is.

    The serial build serves small systems, where thread start-up costs more than it saves.
    ``fastmath`` lets LLVM reorder floating-point arithmetic (faster; results then differ
    from the strict build in the last bits, and pair antisymmetry holds only to round-off).
    The kernels come from ``_force_kernels_template.py`` with the laws filled in, written to
    ``kernel_cache_directory()`` under a name hashed from every source they depend on, so
    Numba's disk cache serves later processes and never serves stale code.
    """
    key = (normal_law, tangential_law, rolling_law, fastmath, clip_normal)
    if key in _KERNELS:
        return _KERNELS[key]
    source, digest = _kernel_module_source(normal_law, tangential_law, rolling_law, fastmath,
                                           clip_normal)
    directory = kernel_cache_directory()
    path = directory / f"force_kernels_{digest}.py"
    try:
        directory.mkdir(parents=True, exist_ok=True)
        if not path.exists():
            fd, tmp = tempfile.mkstemp(dir=directory, suffix=".tmp")
            with os.fdopen(fd, "w") as handle:
                handle.write(source)
            os.replace(tmp, path)
    except OSError:  # read-only home: compile in this process only
        directory = Path(tempfile.mkdtemp(prefix="grainflow-kernels-"))
        path = directory / f"force_kernels_{digest}.py"
        path.write_text(source)
    module = _import_generated(path, f"grainflow_force_kernels_{digest}")
    kernels = {"parallel": (module.pair_kernels[0], module.wall_kernels[0]),
               "serial": (module.pair_kernels[1], module.wall_kernels[1]),
               "contact": module.contact}  # the pointwise contact (dem.contact_trace)
    _KERNELS[key] = kernels
    return kernels
