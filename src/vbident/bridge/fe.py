"""Finite-element bridges built with OpenSeesPy and reduced to modes (paper Section 2.2).

This is the only module that touches OpenSees. OpenSees keeps one global model per process, so
every build runs in a fresh interpreter (``python -m vbident.bridge.fe``) that returns plain
arrays; nothing of OpenSees' state leaks into the caller, its console chatter goes to a log
that is kept only if the build fails (``cache_dir()/logs``; the error is one bounded line), and
a build can never see another's model. The build process ends with its parent, however that
ends (:func:`die_with_parent`), and is stopped after ``fe_seconds`` (:mod:`vbident.budget`);
a mesh of more than ``fe_nodes`` nodes is refused before it starts. Results are
cached on disk keyed by the inputs (see :func:`cache_dir`), so a repeated run does not rebuild.

Slab (``kind = "slab"``, the paper's Section 4 bridge)
    A flat plate of ``ShellMITC4`` elements (``ElasticMembranePlateSection``) on a regular
    ``mesh = [along, across]`` grid, simply supported along both ends (w = 0 on x = 0 and
    x = L), the long edges free. Only the plate-bending DOFs (w, theta_x, theta_y) are kept:
    for a flat plate bending and membrane action are uncoupled, so restraining u_x, u_y and the
    drilling rotation removes the in-plane modes (which have no vertical motion) without
    changing the bending modes. The paper prints E = 210 GPa; 21 GPa is the usual value for
    concrete (and what its frequencies suggest) -- ``youngs_modulus`` is configurable, and the
    frequencies scale with sqrt(E).

Girder-deck bridge (``kind = "girder"``, the Cypress Bayou span of Section 5.1)
    Deck of ``ShellMITC4`` shells (all six DOFs: composite action needs the membrane) on
    longitudinal girders modelled as **eccentric** ``elasticBeamColumn`` elements at the girder
    centroid, tied to the deck nodes above by rigid links (``rigidLink beam``). Eccentric beams
    are chosen over an equivalent composite section because they give the composite stiffness
    from the geometry (no effective-width assumption), and the girder's own axial strain and
    curvature -- hence the bottom-flange strain the field sensors measure -- come straight out
    of the model. Diaphragms at both ends and at midspan are beams between girder nodes, not
    connected to the deck (as in the paper). Bearings are zero-length springs at the girder
    ends: vertical ``E_b A_b / t_b``, horizontal shear ``G_b A_b / t_b`` with ``G_b = E_b / 3``
    unless ``bearing_shear_modulus`` is given.

Modes
    Frequencies from OpenSees' eigen solver; vertical shapes ``u_z`` on the deck nodes,
    mass-normalised here with the model's mass matrix, which is known exactly: the shells'
    consistent translational mass ``rho h int N_i N_j dA`` (u_x, u_y, u_z; ShellMITC4 carries no
    rotary inertia -- checked against OpenSees' own mass matrix in the tests) plus lumped nodal
    masses for girders and diaphragms.

Strain shapes (bottom longitudinal strain, tension positive)
    With ``w' = -theta_y`` (right-hand rotation about y), a fibre at height z above the
    reference surface strains ``eps = u_x,x + z theta_y,x``. Slab: reference = mid-surface,
    u_x = 0, bottom at z = -h/2, so ``eps = -(h/2) theta_y,x``. Girder: reference = girder
    centroid, bottom flange at z = -y_b, so ``eps = u_x,x - y_b theta_y,x`` from the girder
    nodes' u_x and theta_y. The x-derivatives differentiate the elements' linear (along x)
    interpolation of the nodal values and average the two elements meeting at a node -- a
    central difference on the regular grid (one-sided second order at the ends). This replaces
    the paper's Eq. 26, a difference of displacements. For a girder bridge the deck nodes on a
    girder line carry that girder's bottom-flange strain, nodes between girders the linear
    interpolation across y of the two neighbouring girders (put strain sensors on girder lines).
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import hashlib
import importlib.util
import json
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import sparse

from vbident import budget
from vbident.bridge.files import read_modal_npz, write_modal_npz
from vbident.bridge.modal import ModalBridge

BUILDER_VERSION = "fe-1"
"""Part of every cache key: bump when a builder changes its output."""


# ============================================================================ inputs
@dataclass(frozen=True)
class SlabModel:
    """Inputs of the slab bridge. Defaults: the paper's slab (Section 4), E as printed."""

    length: float = 12.0
    width: float = 8.0
    thickness: float = 0.3
    youngs_modulus: float = 210e9
    density: float = 2300.0
    poisson_ratio: float = 0.15
    damping_ratio: float = 0.0
    modes: int = 50
    mesh: tuple[int, int] = (48, 32)

    def __post_init__(self) -> None:
        for f in ("length", "width", "thickness", "youngs_modulus", "density"):
            if not getattr(self, f) > 0:
                raise ValueError(f"{f} must be > 0, got {getattr(self, f)!r}")
        if not 0 <= self.poisson_ratio < 0.5:
            raise ValueError(f"poisson_ratio must be in [0, 0.5), got {self.poisson_ratio!r}")
        if len(self.mesh) != 2 or min(self.mesh) < 2:
            raise ValueError(f"mesh must be [elements along >= 2, elements across >= 2], got {self.mesh!r}")
        object.__setattr__(self, "mesh", (int(self.mesh[0]), int(self.mesh[1])))
        ndof = 3 * (self.mesh[0] - 1) * (self.mesh[1] + 1)
        if not 1 <= self.modes < ndof - 1:
            raise ValueError(f"modes = {self.modes}: the mesh {list(self.mesh)} allows 1..{ndof - 2}")
        budget.check_modes(self.modes)

    @property
    def deck_nodes(self) -> int:
        """Nodes of the mesh."""
        return (self.mesh[0] + 1) * (self.mesh[1] + 1)


@dataclass(frozen=True)
class GirderModel:
    """Inputs of the girder-deck bridge. Defaults: the Cypress Bayou span (Section 5.1), with
    the strain-updated material set; every assumed dimension is marked (assumed)."""

    span: float = 16.764                      # 55 ft
    girders: int = 7
    girder_spacing: float = 2.13              # 7 ft
    overhang: float = 0.914                   # (assumed) 3 ft from the outer girder to the edge
    deck_thickness: float = 0.1905            # (assumed) 7.5 in
    haunch: float = 0.0254                    # (assumed) 1 in between deck soffit and girder top
    deck_modulus: float = 29.44e9
    girder_modulus: float = 35.87e9
    diaphragm_modulus: float = 10.07e9
    deck_density: float = 2693.0
    girder_density: float = 2500.0            # (assumed) prestressed concrete girders and diaphragms
    poisson_ratio: float = 0.2                # (assumed) concrete
    bearing_modulus: float = 53.5e6
    bearing_area: float = 0.3556 * 0.2286     # (assumed) 14 in x 9 in pad
    bearing_thickness: float = 0.0508         # (assumed) 2 in
    bearing_shear_modulus: float | None = None  # default bearing_modulus / 3 (incompressible rubber)
    # AASHTO Type II girder (AASHTO/PCI tables): depth 36 in, area 369 in^2, I 50,979 in^4,
    # centroid 15.83 in above the bottom; lateral I 5,333 in^4 and J 5,200 in^4 (assumed)
    girder_depth: float = 0.9144
    girder_area: float = 0.23806
    girder_inertia: float = 0.021219
    girder_centroid: float = 0.4021
    girder_lateral_inertia: float = 0.0022197
    girder_torsion: float = 0.0021644
    diaphragm_width: float = 0.2032           # (assumed) 8 in
    diaphragm_depth: float = 0.6096           # (assumed) 24 in
    damping_ratio: float = 0.0
    modes: int = 30
    mesh: tuple[int, int] = (20, 2)           # elements along the span, deck elements per spacing

    def __post_init__(self) -> None:
        for f in ("span", "girder_spacing", "deck_thickness", "deck_modulus", "girder_modulus",
                  "diaphragm_modulus", "deck_density", "girder_density", "bearing_modulus",
                  "bearing_area", "bearing_thickness", "girder_depth", "girder_area", "girder_inertia",
                  "girder_centroid", "girder_lateral_inertia", "girder_torsion", "diaphragm_width",
                  "diaphragm_depth"):
            if not getattr(self, f) > 0:
                raise ValueError(f"{f} must be > 0, got {getattr(self, f)!r}")
        if self.girders < 2:
            raise ValueError(f"girders must be >= 2, got {self.girders!r}")
        if self.overhang < 0 or self.haunch < 0:
            raise ValueError("overhang and haunch must be >= 0")
        if len(self.mesh) != 2 or self.mesh[0] < 2 or self.mesh[0] % 2 or self.mesh[1] < 1:
            raise ValueError(f"mesh must be [even number of elements along >= 2, elements per girder "
                             f"spacing >= 1], got {self.mesh!r}")
        object.__setattr__(self, "mesh", (int(self.mesh[0]), int(self.mesh[1])))
        ndof = 6 * self.deck_nodes           # the girder nodes follow the deck (rigid links)
        if not 1 <= self.modes < ndof - 1:
            raise ValueError(f"modes = {self.modes}: the mesh {list(self.mesh)} allows 1..{ndof - 2}")
        budget.check_modes(self.modes)

    @property
    def deck_nodes(self) -> int:
        """Nodes of the deck mesh (lines: the girders, ``mesh[1]`` per spacing between them, and
        the two edges when there is an overhang)."""
        across = self.mesh[1] * (self.girders - 1) + 1 + (2 if self.overhang > 0 else 0)
        return (self.mesh[0] + 1) * across

    @property
    def width(self) -> float:
        return 2 * self.overhang + (self.girders - 1) * self.girder_spacing

    @property
    def girder_y(self) -> np.ndarray:
        """Lateral positions of the girder lines (m)."""
        return self.overhang + self.girder_spacing * np.arange(self.girders)


# ============================================================================ meshes
def _grid(xs: np.ndarray, ys: np.ndarray):
    """Nodes (x, y) of a regular grid, index (i along x, j across) -> i * ny + j, and its quads
    (counter-clockwise seen from +z)."""
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    nx, ny = xs.size, ys.size
    idx = np.arange(nx * ny).reshape(nx, ny)
    quads = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], axis=-1).reshape(-1, 4)
    return X.ravel(), Y.ravel(), quads


def consistent_mass(x: np.ndarray, y: np.ndarray, quads: np.ndarray, rho_h: float) -> sparse.csr_matrix:
    """``rho h int N_i N_j dA`` over bilinear quads (2 x 2 Gauss, exact): the translational mass
    of each direction of a ShellMITC4 deck, (n x n)."""
    g = np.array([-1.0, 1.0]) / np.sqrt(3.0)
    sa = np.array([-1.0, 1.0, 1.0, -1.0])
    ta = np.array([-1.0, -1.0, 1.0, 1.0])
    X, Y = x[quads], y[quads]
    Me = np.zeros((quads.shape[0], 4, 4))
    for s in g:
        for t in g:
            N = 0.25 * (1 + s * sa) * (1 + t * ta)
            Ns = 0.25 * sa * (1 + t * ta)
            Nt = 0.25 * ta * (1 + s * sa)
            det = (X @ Ns) * (Y @ Nt) - (X @ Nt) * (Y @ Ns)
            Me += det[:, None, None] * np.outer(N, N)[None]
    rows = np.repeat(quads, 4, axis=1).ravel()
    cols = np.tile(quads, (1, 4)).ravel()
    return sparse.csr_matrix((rho_h * Me.ravel(), (rows, cols)), shape=(x.size, x.size))


# ============================================================================ child process
def _load_opensees():
    """Import OpenSeesPy. Its Linux wheel bundles BLAS/LAPACK in ``openseespylinux/lib`` but
    only the extension's RUNPATH points there, so the bundled LAPACK cannot find the bundled
    BLAS on a machine without a system BLAS: load them first (they are then known by soname)."""
    spec = importlib.util.find_spec("openseespylinux")
    if spec is not None and spec.origin:
        lib = Path(spec.origin).parent / "lib"
        for name in ("libquadmath.so.0", "libgfortran.so.4", "libgomp.so.1", "libblas.so.3", "liblapack.so.3"):
            if (lib / name).exists():
                with contextlib.suppress(OSError):
                    ctypes.CDLL(str(lib / name), mode=ctypes.RTLD_GLOBAL)
    import openseespy.opensees as ops
    return ops


PARENT_POLL_S = 0.5
"""The build process checks this often (s) that the process that started it is alive."""
PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int, death_signal: bool = True) -> None:
    """Make this process end when ``parent_pid`` (the process that started it) ends, however it
    ends (SIGKILL included): on Linux the kernel's parent-death signal (``prctl
    PR_SET_PDEATHSIG``, SIGKILL; only with ``death_signal``: the kernel sends it when the
    parent's *thread* that started us ends, so a parent that builds from a worker thread asks
    for the watchdog alone), and everywhere a watchdog thread that polls ``os.getppid()``
    every ``PARENT_POLL_S`` and exits when the parent is gone (it runs between OpenSees calls)."""
    if death_signal and sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() != parent_pid:                # the parent ended before we got here
        os._exit(3)

    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL_S)
            if os.getppid() != parent_pid:
                os._exit(3)

    threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


def _worker_main(task: str, payload_path: str, out_path: str, parent_pid: str = "",
                 death_signal: str = "1") -> None:
    """Entry point of the build process (``python -m vbident.bridge.fe TASK IN OUT PARENT_PID
    DEATH_SIGNAL``)."""
    if parent_pid:
        die_with_parent(int(parent_pid), death_signal == "1")
    payload = json.loads(Path(payload_path).read_text())
    ops = _load_opensees()
    out = {"slab": _slab_in_opensees, "girder": _girder_in_opensees}[task](ops, payload)
    np.savez(out_path, **{k: np.asarray(v) for k, v in out.items()})


MESSAGE_CHARACTERS = 200
"""A line of the build's output quoted in an error message is cut to this many characters."""


def _cut(text: str, n: int = MESSAGE_CHARACTERS) -> str:
    text = " ".join(text.split())
    return text if len(text) <= n else text[:n] + "..."


def _failure(task: str, returncode: int, log: str, log_path: Path | None) -> str:
    """One bounded line for a failed build: how the process ended, the last Python error line
    and the first line in which OpenSees reports an error; the whole output is in the log."""
    lines = [ln.strip() for ln in log.splitlines() if ln.strip()]
    if returncode < 0:
        try:
            name = signal.Signals(-returncode).name
        except ValueError:
            name = f"signal {-returncode}"
        how = f"the OpenSees {task} process was killed by {name}"
        if -returncode == signal.SIGSEGV:
            how += " (a crash inside OpenSees; a mesh this large or this fine across may be beyond it: a coarser bridge.mesh)"
    else:
        how = f"the OpenSees {task} process exited with code {returncode}"
    errors = [ln for ln in lines if re.match(r"^[A-Za-z_][\w.]*(Error|Exception)\b.*", ln)]
    said = [ln for ln in lines if re.search(r"error|fail", ln, re.I) and not ln.startswith(("File ", "Traceback"))
            and ln not in errors]
    text = how
    if errors:
        text += f": {_cut(errors[-1])}"
    if said:
        text += f"; OpenSees: {_cut(said[0])!r}"
    if log_path is not None:
        text += f" (full output: {log_path})"
    return text


def _keep_log(task: str, log: str) -> Path | None:
    """The failed build's whole output, kept in ``cache_dir()/logs`` (None if it cannot be)."""
    try:
        folder = cache_dir() / "logs"
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{task}-build-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.log"
        path.write_text(log[-1_000_000:])
        return path
    except OSError:
        return None


def _run_isolated(task: str, payload: dict) -> dict:
    """Run one OpenSees build in a fresh interpreter; return its arrays. The build process
    ends with this one (:func:`die_with_parent`), is killed if this one is interrupted (Ctrl-C,
    SIGTERM made an exception by the command line) and after ``fe_seconds`` (the work budget);
    its console output is kept only if it fails, and the error is one bounded line."""
    lim = budget.current()
    main = threading.current_thread() is threading.main_thread()
    with tempfile.TemporaryDirectory() as tmp:
        pin, pout, plog = (os.path.join(tmp, n) for n in ("in.json", "out.npz", "build.log"))
        Path(pin).write_text(json.dumps(payload))
        with open(plog, "wb") as log:
            proc = subprocess.Popen([sys.executable, "-m", "vbident.bridge.fe", task, pin, pout,
                                     str(os.getpid()), "1" if main else "0"],
                                    stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
            try:
                returncode = proc.wait(timeout=None if math.isinf(lim.fe_seconds) else lim.fe_seconds)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
                budget.refuse(f"the OpenSees {task} build", f"still running after {lim.fe_seconds:g} s (stopped)",
                              "fe_seconds", lim, 4 * lim.fe_seconds, "use a coarser mesh")
            except BaseException:                     # Ctrl-C, SIGTERM: the build ends with us
                proc.kill()
                proc.wait()
                raise
        if returncode != 0 or not os.path.exists(pout):
            text = Path(plog).read_text(errors="replace")
            raise RuntimeError(_failure(task, returncode, text, _keep_log(task, text)))
        with np.load(pout, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}


def _check_size(kind: str, model) -> None:
    """The work budget of a build (:func:`vbident.budget.check_fe_nodes`), before it starts."""
    budget.check_fe_nodes(kind, model.deck_nodes, model.mesh)


def _eigen(ops, n_modes: int) -> np.ndarray:
    ops.wipeAnalysis()
    ops.constraints("Transformation")
    ops.numberer("RCM")
    ops.system("BandGeneral")
    lam = np.array(ops.eigen(n_modes), dtype=float)
    if lam.size != n_modes or np.any(lam <= 0):
        raise RuntimeError(f"eigen returned {lam.size} eigenvalues, some not positive: {lam[:5]}")
    return lam


def _static(ops, cases: list, tags: np.ndarray) -> np.ndarray:
    """Deflection u_z at ``tags`` for each load case, a list of vertical point loads
    [(node tag, P downward), ...]; returns (cases, len(tags))."""
    out = []
    for c, loads in enumerate(cases):
        ops.wipeAnalysis()
        ops.reset()
        ops.timeSeries("Constant", 100 + c)
        ops.pattern("Plain", 100 + c, 100 + c)
        for tag, P in loads:
            ops.load(int(tag), 0.0, 0.0, -float(P), 0.0, 0.0, 0.0)
        ops.constraints("Transformation")
        ops.numberer("RCM")
        ops.system("BandGeneral")
        ops.test("NormDispIncr", 1e-12, 10)
        ops.algorithm("Linear")
        ops.integrator("LoadControl", 1.0)
        ops.analysis("Static")
        if ops.analyze(1) != 0:
            raise RuntimeError(f"static analysis of load case {c} failed")
        out.append([ops.nodeDisp(int(t), 3) for t in tags])
        ops.remove("loadPattern", 100 + c)
    return np.array(out)


def _mass_matrix_uz(ops, tags: np.ndarray) -> np.ndarray:
    """OpenSees' own assembled mass matrix restricted to the u_z DOFs of ``tags`` (dense; for
    checking the mass normalisation on small meshes)."""
    ops.wipeAnalysis()
    ops.system("FullGeneral")
    ops.numberer("Plain")
    ops.constraints("Plain")
    ops.integrator("GimmeMCK", 1.0, 0.0, 0.0)
    ops.algorithm("Linear")
    ops.analysis("Transient")
    ops.analyze(1, 0.0)
    n = ops.systemSize()
    M = np.array(ops.printA("-ret")).reshape(n, n)
    eq = np.array([ops.nodeDOFs(int(t))[2] for t in tags])
    out = np.zeros((tags.size, tags.size))
    ok = eq >= 0
    out[np.ix_(ok, ok)] = M[np.ix_(eq[ok], eq[ok])]
    return out


def _slab_in_opensees(ops, p: dict) -> dict:
    nx, ny = p["mesh"]
    xs, ys = np.linspace(0, p["length"], nx + 1), np.linspace(0, p["width"], ny + 1)
    x, y, quads = _grid(xs, ys)
    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    for k in range(x.size):
        ops.node(k + 1, float(x[k]), float(y[k]), 0.0)
        support = x[k] == 0.0 or x[k] == p["length"]
        # plate bending only: u_x, u_y and the drilling rotation restrained everywhere
        ops.fix(k + 1, 1, 1, 1 if support else 0, 0, 0, 1)
    ops.section("ElasticMembranePlateSection", 1, p["youngs_modulus"], p["poisson_ratio"],
                p["thickness"], p["density"])
    for e, q in enumerate(quads):
        ops.element("ShellMITC4", e + 1, *[int(n) + 1 for n in q], 1)
    out = {"x": x, "y": y, "quads": quads}
    tags = np.arange(1, x.size + 1)
    if p.get("static_cases"):
        out["static_w"] = _static(ops, [[(n + 1, P) for n, P in case] for case in p["static_cases"]], tags)
        return out
    if p.get("mass_matrix"):
        out["M_uz"] = _mass_matrix_uz(ops, tags)
        return out
    lam = _eigen(ops, p["modes"])
    out["lambda"] = lam
    out["uz"] = np.array([[ops.nodeEigenvector(int(t), k + 1, 3) for k in range(lam.size)] for t in tags])
    out["ry"] = np.array([[ops.nodeEigenvector(int(t), k + 1, 5) for k in range(lam.size)] for t in tags])
    return out


def _girder_layout(p: dict):
    nx, per = p["mesh"]
    xs = np.linspace(0, p["span"], nx + 1)
    gy = p["overhang"] + p["girder_spacing"] * np.arange(p["girders"])
    inner = [gy[0] + p["girder_spacing"] * k / per for k in range(per * (p["girders"] - 1) + 1)]
    ys = np.unique(np.round(np.concatenate([[0.0], inner, [gy[-1] + p["overhang"]]]), 12))
    return xs, ys, gy


def _girder_in_opensees(ops, p: dict) -> dict:
    xs, ys, gy = _girder_layout(p)
    x, y, quads = _grid(xs, ys)
    nd = x.size
    nxn = xs.size
    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    for k in range(nd):
        ops.node(k + 1, float(x[k]), float(y[k]), 0.0)
    ops.section("ElasticMembranePlateSection", 1, p["deck_modulus"], p["poisson_ratio"],
                p["deck_thickness"], p["deck_density"])
    for e, q in enumerate(quads):
        ops.element("ShellMITC4", e + 1, *[int(n) + 1 for n in q], 1)
    zg = -(p["deck_thickness"] / 2 + p["haunch"] + p["girder_depth"] - p["girder_centroid"])
    gtag = np.zeros((gy.size, nxn), dtype=int)
    lumped = {}                                       # node tag -> lumped translational mass
    t = nd
    jdeck = [int(np.argmin(np.abs(ys - g))) for g in gy]
    for g, yg in enumerate(gy):
        for i, xi in enumerate(xs):
            t += 1
            ops.node(t, float(xi), float(yg), zg)
            gtag[g, i] = t
            ops.rigidLink("beam", int(i * ys.size + jdeck[g] + 1), t)
    ops.geomTransf("Linear", 1, 0.0, 0.0, 1.0)       # girders: local z = global Z
    ops.geomTransf("Linear", 2, 0.0, 0.0, 1.0)       # diaphragms along y
    Eg, nu = p["girder_modulus"], p["poisson_ratio"]
    e = len(quads)
    dx = np.diff(xs)
    mline = p["girder_density"] * p["girder_area"]
    for g in range(gy.size):
        for i in range(nxn - 1):
            e += 1
            # elasticBeamColumn: A E G J Iy Iz; Iy (about local y = horizontal) is vertical bending
            ops.element("elasticBeamColumn", e, int(gtag[g, i]), int(gtag[g, i + 1]), p["girder_area"], Eg,
                        Eg / (2 * (1 + nu)), p["girder_torsion"], p["girder_inertia"],
                        p["girder_lateral_inertia"], 1)
            for n in (gtag[g, i], gtag[g, i + 1]):
                lumped[int(n)] = lumped.get(int(n), 0.0) + mline * dx[i] / 2
    Ed = p["diaphragm_modulus"]
    bw, dd = p["diaphragm_width"], p["diaphragm_depth"]
    Ad, Iyd, Izd = bw * dd, bw * dd**3 / 12, dd * bw**3 / 12
    a, b = max(bw, dd), min(bw, dd)
    Jd = a * b**3 * (1 / 3 - 0.21 * b / a * (1 - b**4 / (12 * a**4)))
    md = p["girder_density"] * Ad
    for i in (0, (nxn - 1) // 2, nxn - 1):
        for g in range(gy.size - 1):
            e += 1
            ops.element("elasticBeamColumn", e, int(gtag[g, i]), int(gtag[g + 1, i]), Ad, Ed,
                        Ed / (2 * (1 + nu)), Jd, Iyd, Izd, 2)
            for n in (gtag[g, i], gtag[g + 1, i]):
                lumped[int(n)] = lumped.get(int(n), 0.0) + md * p["girder_spacing"] / 2
    for n, mval in lumped.items():
        ops.mass(n, mval, mval, mval, 0.0, 0.0, 0.0)
    kv = p["bearing_modulus"] * p["bearing_area"] / p["bearing_thickness"]
    gb = p["bearing_shear_modulus"] if p["bearing_shear_modulus"] is not None else p["bearing_modulus"] / 3
    kh = gb * p["bearing_area"] / p["bearing_thickness"]
    ops.uniaxialMaterial("Elastic", 1, kv)
    ops.uniaxialMaterial("Elastic", 2, kh)
    for g in range(gy.size):
        for i in (0, nxn - 1):
            t += 1
            ops.node(t, float(xs[i]), float(gy[g]), zg)
            ops.fix(t, 1, 1, 1, 1, 1, 1)
            e += 1
            ops.element("zeroLength", e, t, int(gtag[g, i]), "-mat", 2, 2, 1, "-dir", 1, 2, 3)
    lam = _eigen(ops, p["modes"])
    out = {"x": x, "y": y, "quads": quads, "lambda": lam, "girder_y": gy}
    alltags = list(range(1, nd + 1))
    out["deck_u"] = np.array([[[ops.nodeEigenvector(tg, k + 1, d) for d in (1, 2, 3)] for k in range(lam.size)]
                              for tg in alltags])            # (nd, m, 3)
    out["girder_ux"] = np.array([[[ops.nodeEigenvector(int(tg), k + 1, 1) for k in range(lam.size)]
                                  for tg in row] for row in gtag])   # (G, nx, m)
    out["girder_ry"] = np.array([[[ops.nodeEigenvector(int(tg), k + 1, 5) for k in range(lam.size)]
                                  for tg in row] for row in gtag])
    out["girder_uvw"] = np.array([[[[ops.nodeEigenvector(int(tg), k + 1, d) for d in (1, 2, 3)]
                                    for k in range(lam.size)] for tg in row] for row in gtag])
    out["girder_mass"] = np.array([[lumped.get(int(tg), 0.0) for tg in row] for row in gtag])
    return out


# ============================================================================ cache
def cache_dir() -> Path:
    """Where built modal models are kept: ``$VBIDENT_CACHE_DIR``, else ``~/.cache/vbident``."""
    root = os.environ.get("VBIDENT_CACHE_DIR")
    return Path(root) if root else Path.home() / ".cache" / "vbident"


def _cache_path(kind: str, model) -> Path:
    blob = json.dumps({"kind": kind, "builder": BUILDER_VERSION, **dataclasses.asdict(model)},
                      sort_keys=True, default=list)
    return cache_dir() / f"{kind}-{hashlib.sha256(blob.encode()).hexdigest()[:20]}.npz"


def _cached(kind: str, model, build, use_cache: bool) -> ModalBridge:
    path = _cache_path(kind, model)
    if use_cache and path.is_file():
        try:
            return read_modal_npz(path)
        except Exception:
            path.unlink(missing_ok=True)             # a damaged cache entry is rebuilt
    _check_size(kind, model)                         # a cached model costs nothing: checked only here
    bridge = build(model)
    if use_cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
        write_modal_npz(tmp, bridge)
        os.replace(tmp, path)                        # atomic: concurrent builds never see half a file
    return bridge


# ============================================================================ builders
def _normalise(shapes_all: np.ndarray, M: sparse.spmatrix, extra_mass: np.ndarray | None = None) -> np.ndarray:
    """Scale factors 1/sqrt(phi^T M phi) per mode."""
    gm = np.einsum("im,im->m", shapes_all, M @ shapes_all)
    if extra_mass is not None:
        gm = gm + extra_mass
    return 1.0 / np.sqrt(gm)


def _build_slab(model: SlabModel) -> ModalBridge:
    out = _run_isolated("slab", dataclasses.asdict(model))
    x, y, quads = out["x"], out["y"], out["quads"]
    Mz = consistent_mass(x, y, quads, model.density * model.thickness)
    scale = _normalise(out["uz"], Mz)
    uz, ry = out["uz"] * scale, out["ry"] * scale
    nx, ny = model.mesh
    dx = model.length / nx
    # eps_bottom = -(h/2) d(theta_y)/dx, element-wise linear along x, averaged at nodes
    dry = np.gradient(ry.reshape(nx + 1, ny + 1, -1), dx, axis=0, edge_order=2).reshape(ry.shape)
    strain = -(model.thickness / 2) * dry
    f = np.sqrt(out["lambda"]) / (2 * np.pi)
    return ModalBridge(f, np.full(f.size, model.damping_ratio), x, y, uz, strain, quads)


def _build_girder(model: GirderModel) -> ModalBridge:
    p = dataclasses.asdict(model)
    out = _run_isolated("girder", p)
    x, y, quads = out["x"], out["y"], out["quads"]
    Mt = consistent_mass(x, y, quads, model.deck_density * model.deck_thickness)
    du = out["deck_u"]                                               # (nd, m, 3)
    gm = sum(np.einsum("im,im->m", du[:, :, d], Mt @ du[:, :, d]) for d in range(3))
    guvw = out["girder_uvw"]                                         # (G, nx, m, 3)
    gm = gm + np.einsum("gi,gimd,gimd->m", out["girder_mass"], guvw, guvw)
    scale = 1.0 / np.sqrt(gm)
    uz = du[:, :, 2] * scale
    xs, ys, gy = _girder_layout(p)
    dx = model.span / model.mesh[0]
    ux = out["girder_ux"] * scale                                    # (G, nx, m)
    ry = out["girder_ry"] * scale
    eps_g = (np.gradient(ux, dx, axis=1, edge_order=2)
             - model.girder_centroid * np.gradient(ry, dx, axis=1, edge_order=2))   # (G, nx, m)
    # deck nodes: the girder below, or linear across y between girders
    strain = np.empty((xs.size, ys.size, uz.shape[1]))
    for i in range(xs.size):
        for m in range(uz.shape[1]):
            strain[i, :, m] = np.interp(ys, gy, eps_g[:, i, m])
    f = np.sqrt(out["lambda"]) / (2 * np.pi)
    return ModalBridge(f, np.full(f.size, model.damping_ratio), x, y, uz, strain.reshape(-1, uz.shape[1]), quads)


def slab_bridge(model: SlabModel | None = None, *, use_cache: bool = True) -> ModalBridge:
    """Modes of the slab bridge (see module docstring); cached on disk."""
    return _cached("slab", model or SlabModel(), _build_slab, use_cache)


def girder_bridge(model: GirderModel | None = None, *, use_cache: bool = True) -> ModalBridge:
    """Modes of the girder-deck bridge (see module docstring); cached on disk."""
    return _cached("girder", model or GirderModel(), _build_girder, use_cache)


def _slab_node(model: SlabModel, x: float, y: float) -> int:
    nx, ny = model.mesh
    i = int(np.argmin(np.abs(np.linspace(0, model.length, nx + 1) - x)))
    j = int(np.argmin(np.abs(np.linspace(0, model.width, ny + 1) - y)))
    return i * (ny + 1) + j


def slab_static_deflection(model: SlabModel, cases: list[list[tuple[float, float, float]]]):
    """FE static deflection (u_z at every deck node, positive up) of the slab for each load
    case, a list of downward point loads ``[(x, y, P), ...]`` placed at the nearest nodes.
    Returns (x, y, w) with w of shape (cases, nodes)."""
    _check_size("slab", model)
    node_cases = [[(_slab_node(model, lx, ly), float(P)) for lx, ly, P in case] for case in cases]
    out = _run_isolated("slab", {**dataclasses.asdict(model), "static_cases": node_cases})
    return out["x"], out["y"], out["static_w"]


def slab_mass_matrix(model: SlabModel) -> np.ndarray:
    """OpenSees' assembled mass matrix on the u_z DOFs of the slab's nodes (dense, for checks)."""
    _check_size("slab", model)
    return _run_isolated("slab", {**dataclasses.asdict(model), "mass_matrix": True})["M_uz"]


if __name__ == "__main__":
    _worker_main(*sys.argv[1:6])
