"""Parameter sweeps: grids and Monte Carlo samples of step responses, resumable, local or on Dask.

A sweep is a base model (the ``mckibben simulate`` flags) plus grids
(``ki=1:100:50``: 50 evenly spaced values from 1 to 100 inclusive) and
random distributions (``load-ratio=normal:0.1:0.01``) drawn ``samples``
times at every grid point from a seeded generator. Every run is built and
validated before any work starts. Runs are computed by chunks with the
batch engine; each finished chunk is written atomically to
``OUT/chunks/``, so a killed sweep restarts where it stopped without
computing a run twice or losing a row. The executor is this process (all
cores, through numba) or a Dask cluster.
"""

from __future__ import annotations

import hashlib
import io
import itertools
import json
import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .._io import output_dir, write_csv, write_parquet
from .._validate import validate_choice, validate_positive
from ..errors import MckibbenError, ParameterError, SimulationError, SweepInterrupted
from ..sim.batch import METRICS, simulate_batch

__all__ = [
    "PHENOMENOLOGICAL_PARAMS",
    "TWIN_PARAMS",
    "SweepSpec",
    "parse_grid",
    "parse_dist",
    "build_runs",
    "run_sweep",
    "SweepResult",
    "SweepInterrupted",
    "SCHEDULER_TIMEOUT_S",
]

SCHEDULER_TIMEOUT_S = 10.0
"""How long :func:`run_sweep` waits for a Dask scheduler to answer, s."""


PHENOMENOLOGICAL_PARAMS = ("ki", "lag", "period", "xd", "xmax", "load-ratio", "mass-ratio", "viscous-ratio",
                           "fs-ratio", "fk-ratio", "vk")
"""Parameters a phenomenological sweep of the integral controller may vary: k_I (1/(m s)), lag (s), period
(s), x_d and x_max (m), the ratios of Eq. (4) (dimensionless; viscous-ratio in s/m), v_k (m/s). With another
controller (``base["controller"]``) its own numeric flags (its ``OPTIONS``, e.g. ``kp``) replace the first three."""
PLANT_PARAMS = ("xd", "xmax", "load-ratio", "mass-ratio", "viscous-ratio", "fs-ratio", "fk-ratio", "vk")
"""The phenomenological plant's sweepable parameters (and the target x_d)."""
TWIN_PARAMS = ("ki", "period", "xd", "load-kg")
"""Parameters a twin sweep may vary: k_I (bar/(m s)), period (s), x_d (m), load (kg)."""
JOINT_SWEEP_PARAMS = ("ki", "period", "xd", "load-kg", "p0")
"""Parameters a joint sweep may vary: k_I (bar/(rad s)), period (s), the target angle x_d (rad), the load at
the link (kg), the co-contraction pressure P0 (bar)."""
MAX_RUNS = 10_000_000
"""Most runs one sweep may hold (its table of swept values is built in memory up front)."""


def parse_grid(spec: str) -> tuple[str, np.ndarray]:
    """``name=a:b:n`` -> (name, n evenly spaced values from a to b inclusive)."""
    name, sep, rng = spec.partition("=")
    parts = rng.split(":")
    if not sep or len(parts) != 3:
        raise ParameterError(f"`--grid` must look like name=a:b:n; got {spec!r}")
    try:
        a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise ParameterError(f"`--grid {spec}`: a and b must be numbers and n a whole number") from None
    if n < 1:
        raise ParameterError(f"`--grid {spec}`: empty range (n must be >= 1; got {n})")
    if n > MAX_RUNS:
        raise ParameterError(f"`--grid {spec}`: n must be <= {MAX_RUNS:.0e} values; got {n}")
    if n == 1 and a != b:
        raise ParameterError(f"`--grid {spec}`: n = 1 needs a == b")
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ParameterError(f"`--grid {spec}`: bounds must be finite")
    return name.strip(), np.linspace(a, b, n)


def parse_dist(spec: str) -> tuple[str, str, float, float]:
    """``name=uniform:a:b`` or ``name=normal:mean:std`` -> (name, kind, p1, p2)."""
    name, sep, rest = spec.partition("=")
    parts = rest.split(":")
    if not sep or len(parts) != 3 or parts[0] not in ("uniform", "normal"):
        raise ParameterError(f"`--dist` must look like name=uniform:a:b or name=normal:mean:std; got {spec!r}")
    try:
        p1, p2 = float(parts[1]), float(parts[2])
    except ValueError:
        raise ParameterError(f"`--dist {spec}`: parameters must be numbers") from None
    if not (math.isfinite(p1) and math.isfinite(p2)):
        raise ParameterError(f"`--dist {spec}`: parameters must be finite")
    if parts[0] == "uniform" and not p2 > p1:
        raise ParameterError(f"`--dist {spec}`: empty range (b must be > a)")
    if parts[0] == "normal" and not p2 > 0:
        raise ParameterError(f"`--dist {spec}`: std must be > 0")
    return name.strip(), parts[0], p1, p2


@dataclass(frozen=True)
class SweepSpec:
    """Everything that defines a sweep (and its resume identity).

    Parameters
    ----------
    plant : {"phenomenological", "twin", "joint"}
    base : dict
        Base values of every parameter (flag names, SI or the flag's unit).
    grids : dict
        name -> list of values.
    dists : dict
        name -> (kind, p1, p2).
    samples : int
        Draws per grid point (0: no random parameters).
    seed : int
    t_end, dt : float
        s.
    chunk : int
        Runs per chunk.

    Raises
    ------
    ParameterError
        An unknown plant, ``samples``/``seed`` < 0 or ``chunk`` < 1 (or not
        whole), ``samples`` without a distribution, ``t_end``/``dt`` not
        finite and positive or ``dt > t_end``, more than :data:`MAX_RUNS` runs.
    """

    plant: str
    base: dict
    grids: dict = field(default_factory=dict)
    dists: dict = field(default_factory=dict)
    samples: int = 0
    seed: int = 0
    t_end: float = 10.0
    dt: float = 1e-3
    chunk: int = 500

    def __post_init__(self) -> None:
        validate_choice("plant", self.plant, ("phenomenological", "twin", "joint"))
        for name in ("samples", "seed", "chunk"):
            v = getattr(self, name)
            low = 1 if name == "chunk" else 0
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ParameterError(f"`{name}` must be a whole number >= {low}; got {v!r}")
        if self.samples and not self.dists:
            raise ParameterError(f"`samples` = {self.samples} needs at least one distribution (--dist)")
        t_end = validate_positive("t_end", self.t_end, "s")
        if validate_positive("dt", self.dt, "s") > t_end:
            raise ParameterError(f"`dt` must be <= t_end = {t_end:g} s; got {self.dt:g}")
        n = max(1, self.samples)
        for values in self.grids.values():
            n *= len(values)
        if n > MAX_RUNS:
            raise ParameterError(f"a sweep must have <= {MAX_RUNS:.0e} runs; this one has {n}")

    def allowed(self) -> tuple[str, ...]:
        """The parameters this sweep may vary: the plant's and its controller's numeric flags."""
        if self.plant == "twin":
            return TWIN_PARAMS
        if self.plant == "joint":
            return JOINT_SWEEP_PARAMS
        return _controller_flags(self.base.get("controller", "integral")) + PLANT_PARAMS

    def key(self) -> str:
        """A hash of the spec: a resumed sweep must have the same one."""
        blob = json.dumps(asdict(self), sort_keys=True, default=float)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _runs_table(spec: SweepSpec) -> tuple[list[str], np.ndarray]:
    allowed = spec.allowed()
    for name in list(spec.grids) + list(spec.dists):
        if name not in allowed:
            raise ParameterError(
                f"unknown sweep parameter {name!r} for the {spec.plant} plant; allowed: {', '.join(allowed)}"
            )
    both = set(spec.grids) & set(spec.dists)
    if both:
        raise ParameterError(f"parameter(s) {', '.join(sorted(both))} given both a grid and a distribution")
    if spec.dists and spec.samples < 1:
        raise ParameterError("`--dist` needs `--samples N` with N >= 1")
    names = list(spec.grids) + list(spec.dists)
    grid_pts = list(itertools.product(*[spec.grids[n] for n in spec.grids])) or [()]
    reps = max(1, spec.samples)
    rng = np.random.default_rng(spec.seed)
    rows = []
    for gp in grid_pts:
        for _ in range(reps):
            draw = []
            for n in spec.dists:
                kind, a, b = spec.dists[n]
                draw.append(rng.uniform(a, b) if kind == "uniform" else rng.normal(a, b))
            rows.append(list(gp) + draw)
    return names, np.array(rows, dtype=float).reshape(len(rows), len(names))


def _objects(spec: SweepSpec, values: dict):
    """Build (plant, controller, x_d) of one run from base + swept values (validated by the models)."""
    v = dict(spec.base)
    v.update(values)
    if spec.plant == "twin":
        from ..control.pressure import PressureController
        from ..models.presets import load_file, load_preset

        rig = load_file(v["file"]) if v.get("file") else load_preset(v.get("preset") or "rayon")
        plant = rig.plant(v["load-kg"])
        k = v["ki"] if v.get("ki") is not None else rig.k_i
        ctl = PressureController.from_preset(rig, k)
        if v.get("period"):
            import dataclasses

            ctl = dataclasses.replace(ctl, period=v["period"])
        return plant, ctl, v["xd"]
    if spec.plant == "joint":
        return _joint_objects(v)
    from ..models.plant import MusclePlant

    plant = MusclePlant.from_ratios(
        x_max=v["xmax"], load_ratio=v["load-ratio"], mass_ratio=v["mass-ratio"], friction=v["friction"],
        viscous_ratio=v["viscous-ratio"], fs_ratio=v["fs-ratio"], fk_ratio=v["fk-ratio"], vk=v["vk"],
    )
    return plant, _controller(v), v["xd"]


def _joint_objects(v: dict):
    """(plant, controller, x_d) of one joint run: the integral law, ``ki`` in bar/(rad s), no controller lag."""
    from ..control.integral import IntegralController
    from ..models.joint_presets import load_joint_file, load_joint_preset
    from ..models.mckibben import BAR

    preset = load_joint_file(v["file"]) if v.get("file") else load_joint_preset(v.get("preset") or "laas-elbow")
    plant = preset.plant(p0_bar=v.get("p0"), load_kg=v.get("load-kg"), pressure=v.get("pressure"))
    k = v["ki"] if v.get("ki") is not None else getattr(preset, "k_i", None)
    if k is None:
        raise ParameterError(f"{preset.source}: no tuned gain in the joint file; give `ki` (bar/(rad s))")
    period = v.get("period") or plant.default_period
    return plant, IntegralController(k_i=plant.controller_gain(k * BAR), lag=0.0, period=period), v["xd"]


def _controller_flags(name: str) -> tuple[str, ...]:
    """The numeric flags of controller ``name`` (its ``OPTIONS`` whose fields are numbers)."""
    import dataclasses

    from ..control.registry import controller_class

    cls = controller_class(name)
    numeric = {f.name for f in dataclasses.fields(cls) if "float" in str(f.type)}
    return tuple(flag for flag, (fld, _) in getattr(cls, "OPTIONS", {}).items() if fld in numeric)


def _controller(v: dict):
    """The controller of one run from its flag values (absent or None flags keep the class defaults)."""
    from ..control.registry import controller_class, make_controller

    name = v.get("controller", "integral")
    params = {}
    for flag, (fld, _) in getattr(controller_class(name), "OPTIONS", {}).items():
        value = v.get(flag)
        if value is None or (flag == "period" and not value):
            continue
        params[fld] = bool(value) if flag == "anti-windup" else value
    return make_controller(name, **params)


def _build(spec: SweepSpec, names, table, start: int, stop: int):
    objs = []
    for i in range(start, stop):
        values = dict(zip(names, map(float, table[i])))
        try:
            p, c, xd = _objects(spec, values)
            if not p.x_min < xd < p.x_max:
                raise ParameterError(f"`xd` must lie in ({p.x_min:g}, {p.x_max:g}) {p.POSITION_UNIT}; got {xd:g}")
            if c.period is not None and abs(c.period / spec.dt - round(c.period / spec.dt)) > 1e-9:
                raise ParameterError(f"`period` must be a whole multiple of dt = {spec.dt:g} s; got {c.period:g}")
            if c.period is not None and not c.period < spec.t_end:
                raise ParameterError(f"`period` must be shorter than t_end = {spec.t_end:g} s; got {c.period:g}")
        except MckibbenError as exc:
            shown = ", ".join(f"{k}={v:g}" for k, v in values.items())
            raise ParameterError(f"run {i} ({shown}): {exc}") from None
        objs.append((p, c, xd))
    return objs


def build_runs(spec: SweepSpec):
    """All runs' objects, validated; raises ParameterError naming the first bad run."""
    names, table = _runs_table(spec)
    return names, table, _build(spec, names, table, 0, table.shape[0])


def _stable_column(part) -> list[float]:
    """Exact linear stability of each run ``(plant, controller, x_d)`` (1/0), NaN where it does not apply.

    The verdicts of ``analysis.stability.linearise(...).stable`` run by run,
    computed together (:func:`~mckibben.analysis.stability.stability_margins`:
    the plant's pieces once per distinct plant and ``x_d``, the eigenvalues
    on a stack); NaN for a plant without a linearisation (the twin) or a run
    that cannot be linearised.
    """
    from ..analysis.stability import stability_margins

    margin = stability_margins([o[0] for o in part], [o[1] for o in part], [o[2] for o in part])
    return np.where(np.isnan(margin), np.nan, (margin > 0.0).astype(float)).tolist()


def compute_chunk(spec_dict: dict, start: int, stop: int) -> dict[str, list]:
    """Compute runs ``start:stop`` of a sweep (a plain function, so Dask can ship it)."""
    spec = SweepSpec(**spec_dict)
    names, table = _runs_table(spec)
    part = _build(spec, names, table, start, stop)
    res = simulate_batch([o[0] for o in part], [o[1] for o in part], [o[2] for o in part],
                         t_end=spec.t_end, dt=spec.dt)
    out = {"run": list(range(start, stop))}
    for j, n in enumerate(names):
        out[n] = table[start:stop, j].tolist()
    for m in METRICS:
        # On a joint the position is an angle: its columns say rad.
        name = m[:-2] + "_rad" if spec.plant == "joint" and m.endswith("_m") else m
        out[name] = res.table[m].tolist()
    out["stable"] = _joint_stable_column(part) if spec.plant == "joint" else _stable_column(part)
    return out


def _joint_stable_column(part) -> list[float]:
    """Exact linear stability of each joint run at its target angle (1/0; NaN where it cannot be linearised:
    a friction law with a state, or a target no unclipped pressure pair holds)."""
    from ..analysis.joint_stability import linearise_joint
    from ..errors import MckibbenError

    out = []
    for plant, ctl, x_d in part:
        try:
            lin = linearise_joint(plant, x_d, k_i=plant.joint_gain(ctl.k_i), controller=ctl)
            out.append(1.0 if lin.stable else 0.0)
        except MckibbenError:
            out.append(math.nan)
    return out


def _write_chunk(path: Path, cols: dict[str, list]) -> None:
    tmp = path.with_suffix(".tmp")
    names = list(cols)
    with tmp.open("w") as fh:
        fh.write(",".join(names) + "\n")
        for row in zip(*(cols[n] for n in names)):
            fh.write(",".join(repr(float(v)) if not isinstance(v, int) else str(v) for v in row) + "\n")
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _parse_chunk(text: str) -> dict[str, np.ndarray]:
    fh = io.StringIO(text)
    names = fh.readline().strip().split(",")
    data = np.loadtxt(fh, delimiter=",", ndmin=2)
    return {n: data[:, j] for j, n in enumerate(names)}


def _read_chunk(path: Path) -> dict[str, np.ndarray]:
    return _parse_chunk(path.read_text(encoding="utf-8"))


def _load_whole_chunk(path: Path, columns: list[str], start: int, stop: int) -> dict[str, np.ndarray] | None:
    """A chunk on disk, read once, if it is whole (the expected header, one row per run, runs start..stop-1)."""
    try:
        text = path.read_text(encoding="utf-8")
        if not text.endswith("\n") or text.splitlines()[0].split(",") != columns:
            return None
        got = _parse_chunk(text)
    except (OSError, UnicodeDecodeError, ValueError, IndexError):
        return None
    ok = got["run"].shape == (stop - start,) and bool(np.all(got["run"] == np.arange(start, stop)))
    return got if ok else None


def _check_manifest(out: Path, chunks_dir: Path, spec: SweepSpec, n_runs: int) -> None:
    """Refuse an ``out`` folder that holds another sweep, or chunks whose sweep cannot be told."""
    manifest = out / "manifest.json"
    key = spec.key()
    if manifest.exists():
        try:
            old = json.loads(manifest.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise ParameterError(f"{manifest}: unreadable sweep manifest ({exc}); use another --out") from None
        if not isinstance(old, dict):
            raise ParameterError(f"{manifest}: unreadable sweep manifest (not a JSON object); use another --out")
        if old.get("key") != key:
            raise ParameterError(f"{out} holds a different sweep (key {old.get('key')}, this one {key}); use another --out")
        return
    stray = sorted(chunks_dir.glob("chunk-*.csv"))
    if stray:
        raise ParameterError(
            f"{out} has {len(stray)} chunk(s) but no manifest.json, so which sweep they belong to cannot be "
            "checked; use another --out, or delete the chunks folder to start again"
        )
    manifest.write_text(json.dumps({"key": key, "spec": asdict(spec), "runs": n_runs}, default=float, indent=1))


@dataclass(frozen=True)
class SweepResult:
    """The assembled table (one row per run, in run order) and where it was written."""

    table: dict[str, np.ndarray]
    out_dir: Path
    computed_chunks: int
    reused_chunks: int
    elapsed_s: float
    files: tuple[Path, ...]
    damaged_chunks: int = 0
    """Chunks found damaged on resume (cut, garbled) and computed again; counted in ``computed_chunks``."""


def _check_executor(executor: str, scheduler, dask_workers) -> None:
    if executor not in ("local", "dask"):
        raise ParameterError(f"`executor` must be 'local' or 'dask'; got {executor!r}")
    if scheduler is not None:
        host, sep, port = str(scheduler).removeprefix("tcp://").rpartition(":")
        if not str(scheduler).startswith("tcp://") or not sep or not host or not port.isdigit() \
                or not 0 < int(port) < 65536:
            raise ParameterError(f"`scheduler` must look like tcp://HOST:PORT (port 1-65535); got {scheduler!r}")
    if isinstance(dask_workers, bool) or not isinstance(dask_workers, int) or dask_workers < 1:
        raise ParameterError(f"`dask_workers` (--dask-local) must be a whole number >= 1; got {dask_workers!r}")


def run_sweep(spec: SweepSpec, out_dir, *, executor: str = "local", scheduler: str | None = None,
              dask_workers: int = 2, progress: bool = True, fmt: str = "csv") -> SweepResult:
    """Run (or resume) a sweep into ``out_dir``.

    A chunk already in ``out_dir/chunks`` is reused only if it is whole
    (header, one row per run, the right run numbers); a damaged one is
    recomputed. A folder with chunks but no ``manifest.json`` is refused:
    its chunks could belong to another sweep.

    Parameters
    ----------
    executor : {"local", "dask"}
        ``"dask"`` with ``scheduler`` (``tcp://HOST:PORT``, which must
        answer within :data:`SCHEDULER_TIMEOUT_S` s) or a local cluster of
        ``dask_workers`` (>= 1) processes.
    fmt : {"csv", "parquet"}
        Format of the assembled table (chunks are always CSV).

    Raises
    ------
    SweepInterrupted
        On Ctrl-C; the chunks finished so far are kept, and the same call resumes.
    """
    if fmt not in ("csv", "parquet"):
        raise ParameterError(f"`format` must be 'csv' or 'parquet'; got {fmt!r}")
    _check_executor(executor, scheduler, dask_workers)
    t0 = time.perf_counter()
    names, table, _objs = build_runs(spec)  # validate everything before any work
    n_runs = table.shape[0]
    out = output_dir(out_dir)
    chunks_dir = output_dir(out / "chunks")
    _check_manifest(out, chunks_dir, spec, n_runs)
    columns = ["run", *names, *METRICS, "stable"]
    bounds = [(s, min(s + spec.chunk, n_runs)) for s in range(0, n_runs, spec.chunk)]
    path_of = {b: chunks_dir / f"chunk-{b[0]:08d}-{b[1]:08d}.csv" for b in bounds}
    loaded = {b: _load_whole_chunk(path_of[b], columns, *b) for b in bounds if path_of[b].exists()}
    damaged = [b for b, got in loaded.items() if got is None]
    todo = [b for b in bounds if loaded.get(b) is None]
    reused = len(bounds) - len(todo)
    from tqdm import tqdm

    bar = tqdm(total=n_runs, initial=sum(b[1] - b[0] for b in loaded if loaded[b] is not None), unit="run",
               desc="sweep", disable=not progress)
    spec_dict = asdict(spec)
    try:
        if executor == "local":
            for b in todo:
                _write_chunk(path_of[b], compute_chunk(spec_dict, *b))
                bar.update(b[1] - b[0])
        else:
            _run_dask(spec_dict, todo, path_of, bar, scheduler, dask_workers)
    except KeyboardInterrupt:
        done = sum(1 for b in bounds if path_of[b].exists())
        raise SweepInterrupted(
            f"interrupted: {done} of {len(bounds)} chunks saved in {out}; run the same command again to resume"
        ) from None
    finally:
        bar.close()
    parts = [loaded.get(b) or _read_chunk(path_of[b]) for b in bounds]  # kept chunks were read above
    cols = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    if cols["run"].size != n_runs or np.any(np.diff(cols["run"]) != 1):
        raise SimulationError(f"{out}: chunks do not cover runs 0..{n_runs - 1} exactly once")
    files = [_write_table(cols, out / f"results.{fmt}", fmt)]
    return SweepResult(cols, out, len(todo), reused, time.perf_counter() - t0, tuple(files), len(damaged))


def _run_dask(spec_dict, todo, path_of, bar, scheduler, workers) -> None:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        from ..errors import OptionalDependencyError

        raise OptionalDependencyError("the Dask executor needs `pip install 'mckibben[dask]'`") from None
    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout=SCHEDULER_TIMEOUT_S)
        except OSError as exc:
            raise MckibbenError(
                f"`scheduler` {scheduler} did not answer within {SCHEDULER_TIMEOUT_S:g} s ({exc})"
            ) from None
    else:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, host="127.0.0.1", dashboard_address=None,
                               processes=True)
        client = Client(cluster)
    try:
        futures = {client.submit(compute_chunk, spec_dict, b[0], b[1], pure=False): b for b in todo}
        for fut in as_completed(futures):
            b = futures[fut]
            _write_chunk(path_of[b], fut.result())
            bar.update(b[1] - b[0])
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _write_table(cols, path: Path, fmt: str) -> Path:
    if fmt == "parquet":
        return write_parquet(cols, path)
    return write_csv(cols, path, float_format=".10g")

