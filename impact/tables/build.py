"""Building a safe-velocity table: solve the MPC at every node and sub-sample.

Work is split into *chunks* of configuration points (points of the refined
lattice of the configuration axes, in C order); a chunk solves inverse
kinematics once per point and the planner for every material point needed
there. A chunk's result depends only on the spec and its index, so the table is
the same byte for byte whether the chunks run in this process, in a process
pool (the default: all cores) or on a Dask distributed cluster.

Finished chunks are saved in a sidecar folder beside the output
(``OUT.parts/``); after an interrupt, the same command resumes from them. The
sidecar is removed once the table is written.
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import os
import shutil
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from impact.atomic import check_writable, write_bytes_atomic
from impact.errors import ModelError, TableError, UnreachableError
from impact.pools import SignalInterrupt as BuildInterrupted  # SIGTERM/SIGHUP stopped a build (chunks kept)
from impact.pools import end_workers as _end_workers
from impact.pools import stop_on_signals as _stop_on_signals
from impact.tables.conservative import (
    allowed_odd_counts,
    nodes_of,
    refined_shape,
    round_down_float32,
)
from impact.tables.format import POSTURE_CHANNEL_PREFIX, Axis, Status
from impact.tables.grid import GridSpec
from impact.tables.posture import (
    CERTIFICATION_RULE,
    first_order_box_minimum,
    free_joints,
    interpolation_error,
    perturbed_postures,
    recorded_tolerance,
)
from impact.tables.inputs import as_metadata
from impact.tables.node_fit import PROGRAMME_RULES, node_values

CONSERVATIVE_RULE = (
    "v_safe(node) = min over the cells touching the node of the cell minimum; cell minimum = min of the exact "
    "optimum over the cell's corners and interior sub-samples (build.interior); failed samples count as 0; "
    "float32 values rounded down"
)


# ---------------------------------------------------------------------------
# the lattice: which points are solved, and how they are split into chunks
@dataclass(frozen=True)
class Lattice:
    """Axes of the table and the refined lattice of points that the build solves."""

    spec: GridSpec
    axes: tuple[Axis, ...]
    continuous: tuple[bool, ...]
    counts: tuple[int, ...]
    refined: tuple[int, ...]  # refined-lattice shape over all axes
    n_config: int  # number of configuration axes (the first axes)
    config_points: np.ndarray  # (P, n_config) refined indices of configuration points to solve, C order
    allowed: frozenset[int]  # allowed numbers of midpoint coordinates

    @property
    def material_shape(self) -> tuple[int, ...]:
        return self.refined[self.n_config:]

    @property
    def chunk_count(self) -> int:
        return max(1, math.ceil(len(self.config_points) / self.spec.chunk_size))

    def material_points(self, config_odd: int) -> np.ndarray:
        """Refined indices of the material points solved at a configuration point with ``config_odd`` midpoints."""
        shape = self.material_shape
        grid = np.indices(shape).reshape(len(shape), -1).T
        cont = self.continuous[self.n_config:]
        odd = np.zeros(len(grid), dtype=int)
        for j, c in enumerate(cont):
            if c:
                odd += grid[:, j] % 2
        keep = np.isin(config_odd + odd, sorted(self.allowed))
        return grid[keep]

    def chunk(self, index: int) -> np.ndarray:
        size = self.spec.chunk_size
        return self.config_points[index * size:(index + 1) * size]

    def sample_count(self) -> int:
        """Number of MPC solves of the whole build."""
        odd = (self.config_points % 2).sum(axis=1)
        per = {o: len(self.material_points(int(o))) for o in np.unique(odd)}
        return int(sum(per[int(o)] for o in odd))

    def config_value(self, index: np.ndarray) -> np.ndarray:
        """Coordinates (m or rad) of a refined configuration index."""
        return np.array([a.refined()[i] for a, i in zip(self.spec.config_axes, index, strict=True)])


def lattice(spec: GridSpec) -> Lattice:
    axes: list[Axis] = [Axis.regular(a.name, a.unit, a.min, a.max, a.count) for a in spec.config_axes]
    continuous = [True] * len(spec.config_axes)
    if spec.discrete_materials:
        axes.append(Axis.discrete("material", [m.label for m in spec.materials]))
        continuous.append(False)
    else:
        for a in spec.material_axes:
            axes.append(Axis.regular(a.name, a.unit, a.min, a.max, a.count))
            continuous.append(True)
    counts = tuple(a.count for a in axes)
    refined = refined_shape(counts, continuous)
    allowed = allowed_odd_counts(spec.interior, sum(continuous))
    n_config = len(spec.config_axes)
    grid = np.indices(refined[:n_config]).reshape(n_config, -1).T
    config_odd = (grid % 2).sum(axis=1)
    n_material_cont = sum(continuous[n_config:])
    # A configuration point is solved if some material point completes an allowed midpoint count.
    needed = np.zeros(len(grid), dtype=bool)
    for total in allowed:
        needed |= (config_odd <= total) & (total - config_odd <= n_material_cont)
    return Lattice(spec, tuple(axes), tuple(continuous), counts, refined, n_config, grid[needed], allowed)


# ---------------------------------------------------------------------------
# evaluating one chunk (runs in a worker)
@dataclass(frozen=True)
class ChunkResult:
    """Solved samples of one chunk: flat indices into the refined lattice and their values."""

    index: int
    flat: np.ndarray  # int64
    v_max: np.ndarray  # float64, m/s
    effective_mass: np.ndarray  # float64, kg (NaN where not solved)
    binding: np.ndarray  # uint8, impact.plan.Binding code
    status: np.ndarray  # uint8, impact.tables.format.Status node code
    v_cert: np.ndarray  # float64, m/s: v_max certified over the posture tolerance (impact.tables.posture)
    config_flat: np.ndarray  # int64: flat indices of the chunk's points in the refined configuration lattice
    config_q: np.ndarray  # float64 (len(config_flat), nq): their joint angles, rad (NaN where unreachable)

    def to_bytes(self) -> bytes:
        buf = io.BytesIO()
        np.savez(buf, index=np.int64(self.index), flat=self.flat, v_max=self.v_max,
                 effective_mass=self.effective_mass, binding=self.binding, status=self.status, v_cert=self.v_cert,
                 config_flat=self.config_flat, config_q=self.config_q)
        return buf.getvalue()

    @staticmethod
    def from_bytes(data: bytes) -> "ChunkResult":
        with np.load(io.BytesIO(data)) as z:
            return ChunkResult(int(z["index"]), z["flat"], z["v_max"], z["effective_mass"], z["binding"], z["status"],
                               z["v_cert"], z["config_flat"], z["config_q"])


_BLAS_SETTERS = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads", "openblas_set_num_threads64_",
                 "openblas_set_num_threads", "MKL_Set_Num_Threads")


def single_threaded_blas() -> int:
    """Run the BLAS/LAPACK libraries already loaded in this process on one thread; return how many were set.

    The build solves thousands of tiny problems (7 x 7 and 3 x 3 matrices) in
    as many processes as there are cores: threaded BLAS only contends there
    (scipy's 3 x 3 ``expm`` measured 8 ms with the default threads on the 2-core
    build machine, 0.012 ms with one). Each worker calls this once; the
    environment variables cover processes started later.
    """
    import ctypes

    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    try:
        with open("/proc/self/maps") as maps:
            libs = sorted({line.split()[-1] for line in maps if "blas" in line.lower() and ".so" in line})
    except OSError:  # pragma: no cover - not Linux
        return 0
    count = 0
    for path in libs:
        try:
            lib = ctypes.CDLL(path)
        except OSError:  # pragma: no cover
            continue
        for name in _BLAS_SETTERS:
            setter = getattr(lib, name, None)
            if setter is not None:
                setter(ctypes.c_int(1))
                count += 1
                break
    return count


def planner_options(spec: GridSpec):
    """The planner's options for a spec (only the primary LP's optimum matters: no secondary QP)."""
    from impact.errors import PlanError
    from impact.plan import PlanOptions

    try:
        return PlanOptions(horizon=spec.horizon, dt=spec.dt, f_des=spec.force, secondary="none",
                           force_max=spec.force_max, solver=spec.solver, between_samples=spec.between_samples)
    except PlanError as exc:
        raise TableError(f"grid spec [planner]: {exc}") from None


def _last_call_cache(limits: Callable[..., Any]) -> Callable[..., Any]:
    """Planner.limits remembering its last answer: the contact-space limits at ``q`` do not depend on the
    material, so the materials (and robust corners) of one configuration share one computation."""
    last: dict[str, Any] = {}

    def cached(q, normal, *args, **kwargs):
        if any(a is not None for a in args) or any(v is not None for v in kwargs.values()):
            return limits(q, normal, *args, **kwargs)  # a velocity or self-motion reference: not cached
        key = np.asarray(q, dtype=float).tobytes() + np.asarray(normal, dtype=float).tobytes()
        if last.get("key") != key:
            last["value"] = limits(q, normal)
            last["key"] = key
        return last["value"]

    return cached


class _Evaluator:
    """The robot model, the planner and the materials of one spec, built once per worker thread."""

    def __init__(self, spec: GridSpec) -> None:
        from impact.cli.common import build_robot
        from impact.plan import Planner, PlanOptions

        single_threaded_blas()
        self.spec = spec
        self.lattice = lattice(spec)
        self.robot = build_robot(Path(spec.urdf) if spec.urdf else None, spec.tool_frame, spec.limits,
                                 spec.payload_mass, spec.robot,
                                 ",".join(repr(v) for v in spec.f_t_ee) if spec.f_t_ee else None)
        self.planner = Planner(self.robot, planner_options(spec))
        self.planner.limits = _last_call_cache(self.planner.limits)
        self.normal = np.array(spec.normal)
        self.q_ref = np.array(spec.q_ref)
        self.free_joints = free_joints(spec.mode, self.robot.joint_names, [a.name for a in spec.config_axes])
        self.q_min = np.asarray(self.robot.limits.q_min, dtype=float)
        self.q_max = np.asarray(self.robot.limits.q_max, dtype=float)

    def configuration(self, values: np.ndarray) -> np.ndarray:
        """Joint angles of a configuration point; UnreachableError when IK fails."""
        spec = self.spec
        if spec.mode == "position":
            return self.robot.inverse_kinematics(values, self.normal, q_ref=self.q_ref, tol=spec.ik_tolerance,
                                                 posture_gain=spec.ik_posture_gain)
        q = self.q_ref.copy()
        for axis, v in zip(spec.config_axes, values, strict=True):
            q[self.robot.joint_names.index(axis.name)] = v
        return q

    def material(self, index: np.ndarray):
        """The material at a refined material index (a label index when discrete)."""
        spec = self.spec
        if spec.discrete_materials:
            return self.material_at({"material": float(index[0])})
        return self.material_at({a.name: float(a.refined()[i]) for a, i in zip(spec.material_axes, index, strict=True)})

    def material_at(self, coords: dict[str, float]):
        """The material at table coordinates: ``{"material": label index}`` or parameter values."""
        from impact.material import Material

        spec = self.spec
        if spec.discrete_materials:
            return spec.materials[int(coords["material"])].material
        params = dict(spec.material_fixed)
        params.update({k: float(v) for k, v in coords.items()})
        return Material("grid", params["stiffness"], params["damping"], params["max_penetration"])

    def solve(self, q: np.ndarray, material: Any) -> tuple[float, float, int, int]:
        """``(v_max, effective_mass, binding, status)`` of one sample."""
        from impact.plan import PlanStatus, plan_robust

        try:
            if self.spec.robust:
                res, _corner = plan_robust(self.planner, q, material, normal=self.normal)
            else:
                res = self.planner.solve(q, material, normal=self.normal)
        except ModelError:  # the tool cannot move along the normal here (singular Jacobian)
            return 0.0, math.nan, 0, int(Status.INFEASIBLE)
        v = float(res.v_max)
        if res.status is PlanStatus.OPTIMAL and math.isfinite(v):
            return max(0.0, v), float(res.effective_mass), int(res.binding), int(Status.OK)
        if res.status is PlanStatus.INFEASIBLE:
            return 0.0, float(res.effective_mass), int(res.binding), int(Status.INFEASIBLE)
        return 0.0, math.nan, int(res.binding), int(Status.SOLVER_FAILED)

    def run(self, index: int) -> ChunkResult:
        lat = self.lattice
        flats: list[int] = []
        out_v: list[float] = []
        out_m: list[float] = []
        out_b: list[int] = []
        out_s: list[int] = []
        out_c: list[float] = []
        config_flat: list[int] = []
        config_q: list[np.ndarray] = []
        points: dict[int, tuple[np.ndarray, list[Any]]] = {}  # by midpoint count: material indices, materials
        unreachable = (0.0, math.nan, 0, int(Status.UNREACHABLE))
        for cidx in lat.chunk(index):
            odd = int((cidx % 2).sum())
            if odd not in points:
                mats = lat.material_points(odd)
                points[odd] = (mats, [self.material(midx) for midx in mats])
            mats, materials = points[odd]
            try:
                q = self.configuration(lat.config_value(cidx))
            except UnreachableError:
                q = None
            full = np.concatenate([np.broadcast_to(cidx, (len(mats), len(cidx))), mats], axis=1)
            flats.extend(np.ravel_multi_index(tuple(full.T), lat.refined).tolist())
            config_flat.append(int(np.ravel_multi_index(tuple(cidx), lat.refined[:lat.n_config])))
            config_q.append(np.full(len(self.q_ref), math.nan) if q is None else np.asarray(q, dtype=float))
            if q is None:
                answers = [[unreachable] * len(materials)]
            else:  # the posture and its perturbations outside, materials inside: one limits computation each
                answers = [[self.solve(p, material) for material in materials]
                           for p in perturbed_postures(q, self.free_joints, spec_radius(self.spec), self.q_min,
                                                       self.q_max)]
            for j in range(len(materials)):
                v, m, b, s = answers[0][j]
                out_v.append(v)
                out_m.append(m)
                out_b.append(b)
                out_s.append(s)
                out_c.append(first_order_box_minimum(v, [a[j][0] for a in answers[1:]]))  # posture.py
        return ChunkResult(index, np.array(flats, dtype=np.int64), np.array(out_v, dtype=np.float64),
                           np.array(out_m, dtype=np.float64), np.array(out_b, dtype=np.uint8),
                           np.array(out_s, dtype=np.uint8), np.array(out_c, dtype=np.float64),
                           np.array(config_flat, dtype=np.int64),
                           np.array(config_q, dtype=np.float64).reshape(len(config_flat), len(self.q_ref)))


def spec_radius(spec: GridSpec) -> float:
    """The posture tolerance the build certifies (rad)."""
    return float(spec.posture_tolerance)


_WORKER = threading.local()  # per worker thread: the evaluators already built, by spec digest


def evaluate_chunk(spec_json: str, index: int, expected_inputs: str | None = None) -> bytes:
    """Solve chunk ``index`` of the spec given as canonical JSON; the result as bytes (picklable anywhere).

    ``expected_inputs``: the client's input digests (:func:`impact.tables.inputs.to_json`); a worker whose
    limits file, URDF or package versions differ refuses with a TableError naming them (Dask workers on
    other machines read their own copies of the files).
    """
    import socket

    from impact.tables.inputs import changes, combined, from_mapping, input_digests

    cache = getattr(_WORKER, "evaluators", None)
    if cache is None:
        cache = _WORKER.evaluators = {}
    spec = GridSpec.from_json(spec_json)
    local = input_digests(spec)
    if expected_inputs is not None:
        differ = changes(from_mapping(json.loads(expected_inputs)), local)
        if differ:
            raise TableError(f"worker on {socket.gethostname()} has other inputs than the client: "
                             f"{'; '.join(differ)}; give every worker the same files and package versions")
    # keyed by the inputs' contents too: a long-lived worker (a Dask worker, or this process in a serial build)
    # must not reuse a robot model built from a limits file or URDF edited since
    key = spec_json + combined(local)
    evaluator = cache.get(key)
    if evaluator is None:
        cache.clear()
        evaluator = cache[key] = _Evaluator(spec)
    return evaluator.run(index).to_bytes()


# ---------------------------------------------------------------------------
# the sidecar folder of finished chunks
class Sidecar:
    """``OUT.parts/``: the input digests and one ``chunk-NNNNNN.npz`` per finished chunk.

    ``inputs.json`` holds one digest per input that changes a node's value (the
    grid spec, each material, the contents of the limits file and of the URDF,
    the versions of the numerical packages: :mod:`impact.tables.inputs`), and
    ``spec.sha256`` one digest over them all. Chunks of other inputs are never
    resumed: the build refuses, naming the inputs that changed, or with
    ``discard_other`` starts afresh and records why in :attr:`discarded`.
    """

    def __init__(self, out: Path, spec: GridSpec) -> None:
        from impact.tables.inputs import combined, input_digests

        self.folder = Path(str(out) + ".parts")
        self.spec = spec
        self.inputs = input_digests(spec)
        self.digest = combined(self.inputs)
        self.lattice = lattice(spec)
        self.discarded: tuple[str, ...] = ()  # why the chunks found were discarded (empty: none were)

    def _stored_inputs(self):
        from impact.tables.inputs import from_mapping

        try:
            return from_mapping(json.loads((self.folder / "inputs.json").read_text()))
        except (OSError, ValueError):
            return None

    def check_unchanged(self) -> None:
        """TableError if an input changed since the sidecar was opened (e.g. the limits file edited mid-build)."""
        from impact.tables.inputs import changes, combined, input_digests

        now = input_digests(self.spec)
        if combined(now) != self.digest:
            raise TableError(
                f"inputs changed while the build ran: {'; '.join(changes(self.inputs, now))}; the chunks in "
                f"{self.folder} may mix old and new inputs, so no table was written: run the build again with "
                "--force to start over"
            )

    def open(self, discard_other: bool) -> dict[int, ChunkResult]:
        """Finished chunks of these inputs; a sidecar of other inputs is refused (or discarded)."""
        from impact.tables.inputs import changes, to_json

        stamp = self.folder / "spec.sha256"
        self._refuse_foreign()
        if self.folder.exists():
            found = stamp.read_text().strip() if stamp.is_file() else ""
            if found != self.digest:
                why = changes(self._stored_inputs(), self.inputs) or ["the input digests differ"]
                if not discard_other:
                    raise TableError(
                        f"{self.folder} holds chunks computed from other inputs: {'; '.join(why)}; resuming would "
                        "mix two problems: pass --force to discard them and start over (or delete the folder)"
                    )
                self.discarded = tuple(why)
                self._clear()
        if not self.folder.exists():
            self.folder.mkdir()
            write_bytes_atomic(self.folder / "inputs.json", (to_json(self.inputs) + "\n").encode(), force=True)
            write_bytes_atomic(stamp, (self.digest + "\n").encode(), force=True)
            return {}
        done: dict[int, ChunkResult] = {}
        for path in sorted(self.folder.glob("chunk-*.npz")):
            try:
                result = ChunkResult.from_bytes(path.read_bytes())
                self._check(result)
            except Exception:  # noqa: BLE001 - a damaged or foreign chunk is recomputed
                path.unlink(missing_ok=True)
                continue
            done[result.index] = result
        return done

    def _check(self, r: ChunkResult) -> None:
        lat = self.lattice
        n = len(r.flat)
        if not 0 <= r.index < lat.chunk_count or not (len(r.v_max) == len(r.effective_mass) == len(r.binding)
                                                      == len(r.status) == len(r.v_cert) == n):
            raise ValueError("chunk does not fit the lattice")
        if r.config_q.ndim != 2 or len(r.config_q) != len(r.config_flat):
            raise ValueError("chunk postures do not fit its points")
        if n and (int(r.flat.min()) < 0 or int(r.flat.max()) >= math.prod(lat.refined)):
            raise ValueError("chunk indices outside the lattice")

    def save(self, result: ChunkResult) -> None:
        write_bytes_atomic(self.folder / f"chunk-{result.index:06d}.npz", result.to_bytes(), force=True)

    def remove(self) -> None:
        with contextlib.suppress(OSError):
            self._clear()

    # what a sidecar may hold: nothing else is ever read, replaced or deleted
    _OURS = ("inputs.json", "spec.sha256")

    def _is_ours(self, entry: Path) -> bool:
        from impact.atomic import STAGE_PREFIX

        if entry.is_symlink():
            return False
        if entry.is_dir():
            return entry.name.startswith(STAGE_PREFIX)  # an interrupted atomic write
        return entry.name in self._OURS or (entry.name.startswith("chunk-") and entry.name.endswith(".npz"))

    def _refuse_foreign(self) -> None:
        """TableError when OUT.parts is a symlink, a file, or a folder holding anything a build did not write."""
        from impact.atomic import check_folder_writable

        folder = self.folder
        if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
            raise TableError(f"{folder} (where a build keeps its finished chunks) is a symlink or a file, not a "
                             "folder the build made; move it away or choose another output path")
        if folder.is_dir():
            foreign = sorted(e.name for e in folder.iterdir() if not self._is_ours(e))
            if foreign:
                raise TableError(f"{folder} holds {', '.join(foreign[:3])}, which a table build did not write; "
                                 "impact does not touch it: move it away or choose another output path")
            check_folder_writable(folder)
        else:
            check_folder_writable(folder.parent)

    def _clear(self) -> None:
        """Delete the sidecar's own files, then the folder (never anything else it may hold)."""
        if self.folder.is_symlink() or not self.folder.is_dir():
            return
        for entry in self.folder.iterdir():
            if self._is_ours(entry):
                if entry.is_dir():
                    shutil.rmtree(entry)
                else:
                    entry.unlink()
        self.folder.rmdir()


# ---------------------------------------------------------------------------
# schedulers: serial, process pool, Dask
def _serial(spec_json: str, todo: list[int]) -> Iterator[bytes]:
    for i in todo:
        yield evaluate_chunk(spec_json, i)


@contextlib.contextmanager
def _worker_environment() -> Iterator[None]:
    """One thread per BLAS/OpenMP runtime in processes started inside the block (as Dask's nanny does)."""
    names = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
    saved = {n: os.environ.get(n) for n in names}
    for n in names:
        os.environ.setdefault(n, "1")
    try:
        yield
    finally:
        for n, v in saved.items():
            if v is None:
                os.environ.pop(n, None)
            else:
                os.environ[n] = v


def _pool_worker_init() -> None:
    """Ctrl-C is the parent's business: it stops the pool and keeps the finished chunks."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    single_threaded_blas()


def _pool(spec_json: str, todo: list[int], workers: int) -> Iterator[bytes]:
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")  # no fork of a process with threads (progress bar, BLAS)
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_pool_worker_init)
    finished = False
    try:
        with _worker_environment():  # the workers start at the first submit and inherit it
            futures = [pool.submit(evaluate_chunk, spec_json, i) for i in todo]
        for fut in as_completed(futures):
            yield fut.result()
        finished = True
    finally:
        if finished:
            pool.shutdown(wait=True)
        else:  # an interrupt, an error or a consumer that stopped early: do not wait for running chunks
            _end_workers(pool)


def _dask(spec_json: str, todo: list[int], address: str) -> Iterator[bytes]:
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:  # the optional `cluster` extra
        raise TableError("--scheduler needs Dask's distributed package, which is not installed; install the "
                         "cluster extra: pip install 'impact[cluster]' (or build without --scheduler)") from None
    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise TableError(f"cannot reach the Dask scheduler at {address}: {exc}; start one with "
                         "`dask scheduler` and workers with `dask worker ADDRESS`") from None
    try:
        from impact.tables.inputs import input_digests, to_json

        expected = to_json(input_digests(GridSpec.from_json(spec_json)))  # each worker checks its own copies
        futures = client.map(evaluate_chunk, [spec_json] * len(todo), todo, [expected] * len(todo), pure=False)
        for fut in dask_completed(futures):
            yield fut.result()
    finally:
        client.close()


def run_chunks(spec: GridSpec, indices: list[int], *, workers: int = 1,
               scheduler: str | None = None) -> Iterator[ChunkResult]:
    """Solve the given chunks (serially, in a process pool or on a Dask scheduler), in completion order."""
    spec_json = spec.to_json()
    if scheduler:
        stream = _dask(spec_json, indices, scheduler)
    elif workers == 1 or len(indices) <= 1:
        stream = _serial(spec_json, indices)
    else:
        stream = _pool(spec_json, indices, min(workers, len(indices)))
    with contextlib.closing(stream):
        for data in stream:
            yield ChunkResult.from_bytes(data)


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


# ---------------------------------------------------------------------------
# assembling the table
@dataclass(frozen=True)
class BuildReport:
    """What a build did."""

    output: Path
    complete: bool
    nodes: int
    samples: int
    chunks: int
    chunks_resumed: int
    chunks_computed: int
    seconds: float
    scheduler: str
    status_counts: dict[str, int]
    discarded: tuple[str, ...] = ()  # why chunks of an earlier run were discarded (--force), one phrase per input


    @property
    def samples_per_second(self) -> float:
        return self.samples / self.seconds if self.seconds > 0 else math.inf


def assemble(lat: Lattice, results: dict[int, ChunkResult]) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Node channels and metadata from all chunk results."""
    shape = lat.refined
    size = math.prod(shape)
    v = np.full(size, np.inf)
    v_cert = np.full(size, np.inf)
    mass = np.full(size, np.nan)
    binding = np.zeros(size, dtype=np.uint8)
    status = np.full(size, int(Status.NOT_COMPUTED), dtype=np.uint8)
    config_shape = shape[:lat.n_config]
    nq = len(lat.spec.q_ref)
    config_q = np.full((math.prod(config_shape), nq), np.nan)
    config_solved = np.zeros(math.prod(config_shape), dtype=bool)
    for i in range(lat.chunk_count):
        r = results[i]
        v[r.flat] = r.v_max
        v_cert[r.flat] = r.v_cert
        mass[r.flat] = r.effective_mass
        binding[r.flat] = r.binding
        status[r.flat] = r.status
        config_q[r.config_flat] = r.config_q
        config_solved[r.config_flat] = True
    v = v.reshape(shape)
    solved = np.isfinite(v)
    node_v = nodes_of(v, lat.continuous)
    if not np.all(np.isfinite(node_v)):
        raise TableError("internal: a node was not solved")  # pragma: no cover - the lattice includes every node
    safe = node_values(lat.spec.node_rule, v_cert.reshape(shape), lat.continuous)  # posture-certified samples
    node_status = nodes_of(status.reshape(shape), lat.continuous)
    channels = {
        "v_safe": round_down_float32(safe),
        "v_max": round_down_float32(node_v),
        "effective_mass": nodes_of(mass.reshape(shape), lat.continuous).astype(np.float32),
        "binding": nodes_of(binding.reshape(shape), lat.continuous),
        "status": node_status,
    }
    posture_channels, posture_info = _posture_channels(lat, config_q.reshape(config_shape + (nq,)),
                                                       config_solved.reshape(config_shape), node_status.shape)
    channels.update(posture_channels)
    # A node that is not ok may hold NaN mass; an ok node always has a finite one.
    counts = {Status(s).name.lower(): int(np.sum(status.reshape(shape)[solved] == s))
              for s in np.unique(status.reshape(shape)[solved])}
    return channels, {"sample_status_counts": counts, "samples": int(solved.sum()), "posture": posture_info}


def _posture_channels(lat: Lattice, config_q: np.ndarray, solved: np.ndarray,
                      node_shape: tuple[int, ...]) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """``q_node_<i>`` (the node postures of the free joints) and ``posture_tolerance`` channels, and metadata.

    The interpolation error of the node postures is measured at the solved configuration sub-samples;
    a build without any (``interior = "none"``) solves the IK at the cell centres for it here.
    """
    from impact.robot import load_limits, preset_limits

    spec = lat.spec
    limits = load_limits(spec.limits) if spec.limits.endswith(".toml") else preset_limits(spec.limits)
    joints = free_joints(spec.mode, limits.joint_names, [a.name for a in spec.config_axes])
    nc = lat.n_config
    odd_any = (np.indices(solved.shape) % 2).any(axis=0)
    if spec.mode == "position" and spec.posture_tolerance > 0 and not (solved & odd_any).any():
        ev = _Evaluator(spec)
        for c in np.argwhere((np.indices(solved.shape) % 2).all(axis=0)):
            try:
                config_q[tuple(c)] = ev.configuration(lat.config_value(c))
            except UnreachableError:
                continue
            solved[tuple(c)] = True
    error = interpolation_error(config_q, solved, joints)
    tolerance = recorded_tolerance(spec.posture_tolerance, error)
    node_q = config_q[tuple(slice(None, None, 2) for _ in range(nc))]  # (config node shape) + (nq,)
    expand = (slice(None),) * nc + (None,) * (len(node_shape) - nc)
    channels: dict[str, np.ndarray] = {}
    for j in joints:
        channels[f"{POSTURE_CHANNEL_PREFIX}{j}"] = np.ascontiguousarray(np.broadcast_to(
            node_q[..., j][expand], node_shape), dtype=np.float32)
    channels["posture_tolerance"] = np.full(node_shape, round_down_float32(np.array([tolerance]))[0],
                                            dtype=np.float32)
    info = {
        "tolerance_rad": tolerance, "certified_radius_rad": spec.posture_tolerance,
        "interpolation_error_rad": error, "interpolation_points": int((solved & odd_any).sum()),
        "free_joints": list(joints), "free_joint_names": [limits.joint_names[j] for j in joints],
        "channels": [f"{POSTURE_CHANNEL_PREFIX}{j}" for j in joints] + ["posture_tolerance"],
        "rule": CERTIFICATION_RULE,
    }
    return channels, info


def table_metadata(spec: GridSpec, extra: dict[str, Any]) -> dict[str, Any]:
    from impact import __version__
    from impact.plan import Binding
    from impact.robot import load_limits, preset_limits

    limits = load_limits(spec.limits) if spec.limits.endswith(".toml") else preset_limits(spec.limits)
    return {
        "kind": "impact safe-velocity table",
        "impact_version": __version__,
        "spec": spec.canonical(),
        "spec_sha256": spec.digest(),
        "robust": spec.robust,
        "normal": list(spec.normal),
        "joint_names": list(limits.joint_names),
        "mode": spec.mode,
        "planner": {"horizon": spec.horizon, "dt": spec.dt, "f_des": spec.force, "force_max": spec.force_max,
                    "solver": spec.solver, "between_samples": spec.between_samples, "secondary": "none"},
        "conservative": {"rule": PROGRAMME_RULES.get(spec.node_rule, CONSERVATIVE_RULE),
                         "node_rule": spec.node_rule, "interior": spec.interior},
        "margin_source": "none (0 m/s until `impact tables verify --certify`)",
        "binding_codes": {str(int(b)): b.name.lower() for b in Binding},
        "status_codes": {str(int(s)): s.name.lower() for s in Status},
        **extra,
    }


ProgressHook = Callable[[int, int], None]  # (samples done, samples total)


def build_table(spec: GridSpec, out: Path | str, *, workers: int | None = None, scheduler: str | None = None,
                force: bool = False, progress: bool = True, max_chunks: int | None = None) -> BuildReport:
    """Build the table of ``spec`` into ``out``.

    ``workers``: processes of the local pool (default: all cores; 1 runs in this
    process). ``scheduler``: address of a Dask distributed scheduler instead.
    ``max_chunks``: stop after computing that many chunks (the build stays
    resumable; ``BuildReport.complete`` is False and no table is written).
    """
    from impact.tables.format import write_table

    out = Path(out)
    check_writable(out, force)
    planner_options(spec)  # a bad solver or setting fails here, before any work
    lat = lattice(spec)
    sidecar = Sidecar(out, spec)
    results = sidecar.open(discard_other=force)
    resumed = len(results)
    todo = [i for i in range(lat.chunk_count) if i not in results]
    if max_chunks is not None:
        todo = todo[:max(0, max_chunks)]
    workers = default_workers() if workers is None else workers
    if workers < 1:
        raise TableError(f"--workers {workers}: give at least 1")
    total = lat.sample_count()
    done_samples = sum(len(r.flat) for r in results.values())
    if scheduler:
        how = f"dask {scheduler}"
    elif workers == 1 or len(todo) <= 1:
        how = "serial"
    else:
        how = f"process pool x{min(workers, len(todo))}"

    start = time.perf_counter()
    computed = 0
    try:
        with _stop_on_signals(), _progress_bar(progress, total, done_samples, lat, how) as advance:
            stream = run_chunks(spec, todo, workers=workers, scheduler=scheduler)
            with contextlib.closing(stream):  # shuts the pool or the Dask client down, also on Ctrl-C
                for result in stream:
                    sidecar.save(result)  # finished chunks survive an interrupt
                    results[result.index] = result
                    computed += 1
                    advance(len(result.flat))
    except BaseException:
        if not results:  # nothing to resume from: leave no empty sidecar behind
            sidecar.remove()
        raise
    seconds = time.perf_counter() - start
    complete = len(results) == lat.chunk_count
    status_counts: dict[str, int] = {}
    if complete:
        with _stop_on_signals():  # SIGTERM while assembling or writing: no table, the chunks kept, no staging left
            sidecar.check_unchanged()  # a limits file or URDF edited during the build: no table of mixed inputs
            channels, info = assemble(lat, results)
            status_counts = info["sample_status_counts"]
            meta = table_metadata(spec, {"samples": info["samples"], "sample_status_counts": status_counts,
                                         "posture": info["posture"],
                                         "inputs": as_metadata(sidecar.inputs)})
            write_table(out, lat.axes, channels, meta, force=force)
        sidecar.remove()
    return BuildReport(out, complete, spec.node_count(), total, lat.chunk_count, resumed, computed, seconds, how,
                       status_counts, sidecar.discarded)


class _progress_bar:
    """A rich progress bar on stderr (samples, rate, time left), or nothing."""

    def __init__(self, enabled: bool, total: int, done: int, lat: Lattice, how: str) -> None:
        self.enabled, self.total, self.done, self.lat, self.how = enabled, total, done, lat, how
        self.progress = None

    def __enter__(self) -> Callable[[int], None]:
        if not self.enabled:
            return lambda n: None
        from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                                   TimeRemainingColumn)

        from impact.cli.common import err_console

        self.progress = Progress(
            TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("{task.fields[rate]} solves/s"), TimeElapsedColumn(), TextColumn("left"),
            TimeRemainingColumn(), console=err_console, transient=False,
        )
        self.progress.start()
        task = self.progress.add_task(f"{self.lat.spec.node_count()} nodes ({self.how})", total=self.total,
                                      completed=self.done, rate="-")
        t0, first = time.perf_counter(), self.done

        def advance(n: int) -> None:
            self.done += n
            elapsed = time.perf_counter() - t0
            rate = f"{(self.done - first) / elapsed:.0f}" if elapsed > 0 else "-"
            self.progress.update(task, completed=self.done, rate=rate)

        return advance

    def __exit__(self, *exc: object) -> None:
        if self.progress is not None:
            self.progress.stop()
