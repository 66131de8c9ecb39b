"""Benchmarks: the paper's cases under every method, timed side by side in one process; the evaluation floor;
the obstacle-sphere scaling sweep; and the body-sphere fidelity sweep.

Every method's final posture is measured the same way (:func:`measure`): the objective, the target errors and the
clearance against every obstacle sphere (unavoidable pairs left out, as the solver leaves them out). Timings are
wall-clock medians of runs interleaved across methods (one run of each method, then the next round of runs), so
that the load of a shared machine falls on all methods alike; the ratios to multi-run come from those same runs.
"""

from __future__ import annotations

import copy
import json
import math
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import mujoco
import numpy as np

from harness.run import solve_scene
from harness.scene import Scene
from optim.clearance import pair_clearance, self_clearance, unavoidable_pairs
from optim.constraints import Target
from optim.multirun import AvoidanceOptions, predict
from optim.problem import PostureProblem
from optim.seed import reach_seed
from optim.solver import SolverOptions, single_threaded_blas

__all__ = [
    "Posture",
    "Method",
    "Row",
    "measure",
    "our_method",
    "peer_method",
    "METHOD_VARIANTS",
    "run_bench",
    "bench_markdown",
    "write_tables",
    "Floor",
    "evaluation_floor",
    "floor_markdown",
    "fit_exponent",
    "NearbyRow",
    "nearby_scenes",
    "run_nearby",
    "nearby_markdown",
]

COLLISION_TOL_M = 1e-4
"""A final clearance below -0.1 mm counts as a collision (peers stop at their own tolerances, ours at -1e-6)."""


@dataclass(frozen=True, eq=False)
class Posture:
    """What one timed run returned: the posture and the method's own account of the run."""

    q: np.ndarray
    status: str
    rounds: int = 1
    constraints: int = 0
    iterations: int = 0
    evaluations: int = 0
    jacobian_evaluations: int = 0
    detect_time_s: float = 0.0
    message: str = ""


@dataclass(frozen=True)
class Method:
    """A benchmark column: ``prepare(scene)`` (untimed: building models, problems, programs) returns ``solve()``,
    the timed call. ``avoids`` says whether the method avoids obstacles at all (dm_control does not)."""

    name: str
    prepare: Callable[[Scene], Callable[[], Posture]]
    avoids: bool = True
    note: str = ""
    options: AvoidanceOptions | None = None  # this package's methods: their options (for nearby copies)


@dataclass(frozen=True)
class Row:
    """One (case, method) cell: the timings of every run [s], and the measurements of the last run's posture."""

    case: str
    method: str
    times_s: tuple[float, ...]
    status: str
    rounds: int
    constraints: int
    iterations: int
    evaluations: int
    jacobian_evaluations: int
    objective: float
    min_clearance_m: float | None
    min_self_clearance_m: float | None
    target_error_m: float
    detect_time_s: float
    ratio_to_multirun: float | None = None
    flags: tuple[str, ...] = ()
    note: str = ""
    error: str = ""

    @property
    def median_s(self) -> float:
        return statistics.median(self.times_s) if self.times_s else math.nan

    @property
    def min_s(self) -> float:
        return min(self.times_s) if self.times_s else math.nan

    @property
    def max_s(self) -> float:
        return max(self.times_s) if self.times_s else math.nan

    def to_dict(self) -> dict:
        return {**asdict(self), "median_s": self.median_s, "min_s": self.min_s, "max_s": self.max_s}


# --- measuring a posture --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Measurement:
    objective: float
    target_error_m: float
    min_clearance_m: float | None
    colliding_pairs: int
    min_self_clearance_m: float | None


def measure(scene: Scene, q: np.ndarray) -> Measurement:
    """The objective, the largest target error [m], and the clearances [m] of posture ``q`` in ``scene``."""
    body = scene.body_model()
    problem = PostureProblem(body, scene.targets, scene.obstacles)
    pos = problem.sphere_positions(q)
    excluded = unavoidable_pairs(body, problem.sphere_positions(body.neutral), scene.obstacles)
    clear = pair_clearance(pos, body.sphere_radii, scene.obstacles, excluded, COLLISION_TOL_M)
    gaps = self_clearance(pos, body.sphere_radii, body.self_pairs) if len(body.self_pairs) else np.zeros(0)
    return Measurement(
        objective=problem.objective.value(q),
        target_error_m=float(problem.target_errors(q).max()),
        min_clearance_m=clear.min_gap_m,
        colliding_pairs=len(clear.colliding),
        min_self_clearance_m=float(gaps.min()) if gaps.size else None,
    )


def _flags(m: Measurement, avoids: bool, eps: float = 1e-3) -> tuple[str, ...]:
    flags = []
    if m.colliding_pairs:
        flags.append("COLLIDES" if avoids else "collides (no avoidance)")
    if m.min_self_clearance_m is not None and m.min_self_clearance_m < -COLLISION_TOL_M:
        flags.append("self-collides")
    if m.target_error_m > eps:
        flags.append("MISSES TARGET")
    return tuple(flags)


# --- methods ------------------------------------------------------------------------------------------------


def our_method(name: str, options: AvoidanceOptions, note: str = "") -> Method:
    """One of this package's methods: :func:`optim.multirun.predict` on a problem built once per case."""

    def prepare(scene: Scene) -> Callable[[], Posture]:
        body = scene.body_model()
        problem = PostureProblem(body, scene.targets, scene.obstacles)
        detector = scene.detector() if options.detects(len(scene.obstacles)) else None

        def solve() -> Posture:
            kin = problem.kin
            j0 = kin.jacobian_passes
            r = predict(problem, detector, options)
            return Posture(
                q=np.array([r.q[n] for n in body.joint_names]),
                status=r.status,
                rounds=r.rounds,
                constraints=r.constraints_final,
                iterations=sum(x.solver_iterations for x in r.per_round),
                evaluations=sum(x.evaluations for x in r.per_round),
                jacobian_evaluations=kin.jacobian_passes - j0,
                detect_time_s=sum(x.detect_time_s for x in r.per_round),
                message=r.message,
            )

        return solve

    return Method(name, prepare, avoids=options.method != "none", note=note, options=options)


def peer_method(name: str, start: str = "neutral", **settings) -> Method:
    """A peer library (see :mod:`harness.peers`), started from the neutral posture or from this package's seed."""

    def prepare(scene: Scene) -> Callable[[], Posture]:
        from harness.peers import PEERS

        run = PEERS[name](scene, **settings)
        body = scene.body_model()
        q0 = body.neutral.copy()
        if start == "seed":
            q0 = reach_seed(PostureProblem(body, scene.targets, scene.obstacles), q0)

        def solve() -> Posture:
            with single_threaded_blas():
                r = run(q0)
            return Posture(
                q=r.q, status="converged" if r.success else "failed", iterations=r.iterations, message=r.message
            )

        return solve

    label = ", ".join([f"start {start}"] + [f"{k} {v}" for k, v in settings.items()])
    return Method(f"{name} ({label})", prepare, avoids=name != "dm_control", note=label)


METHOD_VARIANTS: dict[str, Method] = {
    m.name: m
    for m in (
        our_method("basic", AvoidanceOptions(method="basic")),
        our_method("multi-run", AvoidanceOptions()),
        our_method(
            "multi-run paper", AvoidanceOptions(contact_lookahead=0.0), "no contact look-ahead: the paper's method"
        ),
        our_method(
            "multi-run slsqp",
            AvoidanceOptions(solver=SolverOptions(backend="slsqp")),
            "SLSQP in round 0 too (no Newton SQP)",
        ),
        our_method("multi-run warm", AvoidanceOptions(warm_start=True), "warm-started rounds"),
        our_method("multi-run margin 5 mm", AvoidanceOptions(margin_m=0.005), "detection look-ahead 5 mm"),
        our_method("multi-run margin 20 mm", AvoidanceOptions(margin_m=0.02), "detection look-ahead 20 mm"),
        our_method("multi-run self all", AvoidanceOptions(self_avoidance="all"), "all self pairs from round 0"),
    )
}
"""This package's methods and the multi-run variants that are options of :class:`AvoidanceOptions`."""


# --- running --------------------------------------------------------------------------------------------------


def run_bench(
    scenes: dict[str, Scene],
    methods: Sequence[Method],
    *,
    repeats: int = 7,
    slow_s: float = 5.0,
    slow_repeats: int = 3,
    time_slow_warmup: bool = False,
    progress: Callable[[str], None] | None = None,
) -> list[Row]:
    """Time every method on every scene, interleaved: a warm-up run each, then ``repeats`` rounds of one run each.

    A method whose warm-up took longer than ``slow_s`` [s] gets ``slow_repeats`` timed runs instead (the table
    says so); with ``time_slow_warmup`` its warm-up counts as the first of them (for runs of minutes, where a
    process's first-call costs are noise). A method that fails to prepare or run gets a row with the error, and
    the bench goes on.
    """
    solvers: dict[tuple[str, str], Callable[[], Posture]] = {}
    errors: dict[tuple[str, str], str] = {}
    last: dict[tuple[str, str], Posture] = {}
    times: dict[tuple[str, str], list[float]] = {}
    wanted: dict[tuple[str, str], int] = {}
    for case, scene in scenes.items():
        for m in methods:
            key = (case, m.name)
            try:
                solvers[key] = m.prepare(scene)
                t0 = time.perf_counter()
                last[key] = solvers[key]()  # warm-up: lazy imports, allocations, caches
                warm = time.perf_counter() - t0
                wanted[key] = slow_repeats if warm > slow_s else repeats
                times[key] = [warm] if (time_slow_warmup and warm > slow_s) else []
            except Exception as exc:  # a peer's failure is a row, not the end of the bench
                errors[key] = f"{type(exc).__name__}: {exc}"
            if progress:
                progress(f"warm-up {case} / {m.name}" + (f": {errors[key]}" if key in errors else ""))
    for i in range(max(wanted.values(), default=0)):
        for key, solve in solvers.items():
            if key in errors or len(times[key]) >= wanted[key]:
                continue
            try:
                t0 = time.perf_counter()
                last[key] = solve()
                times[key].append(time.perf_counter() - t0)
            except Exception as exc:
                errors[key] = f"{type(exc).__name__}: {exc}"
        if progress:
            progress(f"round {i + 1} of {max(wanted.values())}")
    rows = []
    for case, scene in scenes.items():
        for m in methods:
            key = (case, m.name)
            if key in errors and key not in last:
                rows.append(
                    Row(
                        case,
                        m.name,
                        (),
                        "error",
                        0,
                        0,
                        0,
                        0,
                        0,
                        math.nan,
                        None,
                        None,
                        math.nan,
                        0.0,
                        error=errors[key],
                        note=m.note,
                    )
                )
                continue
            p = last[key]
            meas = measure(scene, p.q)
            n = len(times.get(key, ()))
            note = m.note + (f"; {n} runs (over {slow_s:g} s)" if n and n < repeats else "")
            rows.append(
                Row(
                    case=case,
                    method=m.name,
                    times_s=tuple(times.get(key, ())),
                    status=p.status,
                    rounds=p.rounds,
                    constraints=p.constraints,
                    iterations=p.iterations,
                    evaluations=p.evaluations,
                    jacobian_evaluations=p.jacobian_evaluations,
                    objective=meas.objective,
                    min_clearance_m=meas.min_clearance_m,
                    min_self_clearance_m=meas.min_self_clearance_m,
                    target_error_m=meas.target_error_m,
                    detect_time_s=p.detect_time_s,
                    flags=_flags(meas, m.avoids),
                    note=note.strip("; "),
                    error=errors.get(key, ""),
                )
            )
    return with_ratios(rows)


def with_ratios(rows: Sequence[Row], reference: str = "multi-run") -> list[Row]:
    """Each row's median time over the ``reference`` method's median on the same case."""
    ref = {r.case: r.median_s for r in rows if r.method == reference and r.times_s}
    return [
        replace(r, ratio_to_multirun=(r.median_s / ref[r.case]) if r.case in ref and r.times_s else None) for r in rows
    ]


# --- tables ---------------------------------------------------------------------------------------------------


def _ms(x: float) -> str:
    return "-" if x is None or not math.isfinite(x) else (f"{x * 1e3:.1f}" if x < 10 else f"{x * 1e3:.0f}")


def _mm(x: float | None) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x * 1e3:.3f}"


def bench_markdown(rows: Sequence[Row]) -> str:
    """The bench table as Markdown, one block per case."""
    head = (
        "| method | median [ms] | min | max | runs | x multi-run | rounds | final constraints | iterations "
        "| objective | min clearance [mm] | target error [mm] | status | flags |"
    )
    out = []
    for case in dict.fromkeys(r.case for r in rows):
        out += [f"\n### {case}\n", head, "|" + "---|" * 14]
        for r in (r for r in rows if r.case == case):
            if r.error and not r.times_s:
                out.append(f"| {r.method} | error: {r.error} |" + " |" * 12)
                continue
            ratio = "-" if r.ratio_to_multirun is None else f"{r.ratio_to_multirun:.2f}"
            out.append(
                f"| {r.method} | {_ms(r.median_s)} | {_ms(r.min_s)} | {_ms(r.max_s)} | {len(r.times_s)} | {ratio} "
                f"| {r.rounds} | {r.constraints} | {r.iterations} | {r.objective:.5f} | {_mm(r.min_clearance_m)} "
                f"| {_mm(r.target_error_m)} | {r.status} | {', '.join(r.flags) or 'ok'} |"
            )
    return "\n".join(out) + "\n"


def write_tables(out: Path, stem: str, rows: Sequence, markdown: str, extra: dict | None = None) -> tuple[Path, Path]:
    """Write ``rows`` as ``<stem>.json`` and ``markdown`` as ``<stem>.md`` under ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    js, md = out / f"{stem}.json", out / f"{stem}.md"
    payload = {"rows": [r.to_dict() if hasattr(r, "to_dict") else asdict(r) for r in rows], **(extra or {})}
    js.write_text(json.dumps(payload, indent=1, default=_json_default) + "\n")
    md.write_text(markdown)
    return js, md


def _json_default(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(type(x))


# --- the evaluation floor -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Floor:
    """What one kinematics pass costs [s] on a case, and how a method's wall time compares with its passes.

    ``kin_s``: ``mj_kinematics`` on the avatar-only model; ``jac_s``: ``mj_comPos`` plus every site and body
    sphere Jacobian; ``kin_scene_s``: ``mj_kinematics`` on the full scene (obstacles in the model), and
    ``kin_scene_sleep_s`` the same with MuJoCo's sleeping enabled (static geoms skipped, as the detector runs it).
    ``floor_s`` = passes x kin_s + jacobian passes x jac_s, and ``overhead`` = median wall time / floor_s.
    """

    case: str
    method: str
    kin_s: float
    jac_s: float
    kin_scene_s: float
    kin_scene_sleep_s: float
    evaluations: int
    jacobian_evaluations: int
    iterations: int
    floor_s: float
    wall_s: float
    overhead: float
    scene_geoms: int
    avatar_geoms: int


def _per_call(fn: Callable[[], None], n: int = 2000, batches: int = 7) -> float:
    fn()
    ts = []
    for _ in range(batches):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        ts.append((time.perf_counter() - t0) / n)
    return statistics.median(ts)


def evaluation_cost(scene: Scene) -> tuple[float, float, float, float]:
    """(kinematics, Jacobians, scene kinematics, scene kinematics with sleeping statics) per call [s], medians of 7
    batches: MuJoCo's C cost plus the unavoidable Python call overhead, the floor under any Python driver of this
    problem. The scene is measured on copies of its model with MuJoCo's sleeping off and on."""
    body = scene.body_model()
    m, d = scene.avatar, mujoco.MjData(scene.avatar)
    sites = sorted({body.site_id(t.site) for t in scene.targets})
    geoms = [int(g) for g in body.sphere_geoms]
    J = np.zeros((3, m.nv))
    q = body.neutral.copy()

    def kin():
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)

    def jac():
        mujoco.mj_comPos(m, d)
        for s in sites:
            mujoco.mj_jacSite(m, d, J, None, s)
        for g in geoms:
            mujoco.mj_jacGeom(m, d, J, None, g)

    sleep = int(mujoco.mjtEnableBit.mjENBL_SLEEP)

    def kin_scene(sleeping: bool) -> Callable[[], None]:
        ms = copy.copy(scene.model)
        ms.opt.enableflags = (ms.opt.enableflags | sleep) if sleeping else (ms.opt.enableflags & ~sleep)
        ds = mujoco.MjData(ms)

        def run():
            ds.qpos[:] = q
            mujoco.mj_kinematics(ms, ds)

        return run

    return _per_call(kin), _per_call(jac), _per_call(kin_scene(False), n=500), _per_call(kin_scene(True), n=500)


def evaluation_floor(scenes: dict[str, Scene], rows: Sequence[Row]) -> list[Floor]:
    """The floor of every row of this package's methods (those that count evaluations)."""
    costs = {case: evaluation_cost(scene) for case, scene in scenes.items()}
    out = []
    for r in rows:
        if not r.evaluations or not r.times_s:
            continue
        kin_s, jac_s, kin_scene_s, kin_scene_sleep_s = costs[r.case]
        floor = r.evaluations * kin_s + r.jacobian_evaluations * jac_s
        out.append(
            Floor(
                case=r.case,
                method=r.method,
                kin_s=kin_s,
                jac_s=jac_s,
                kin_scene_s=kin_scene_s,
                kin_scene_sleep_s=kin_scene_sleep_s,
                evaluations=r.evaluations,
                jacobian_evaluations=r.jacobian_evaluations,
                iterations=r.iterations,
                floor_s=floor,
                wall_s=r.median_s,
                overhead=r.median_s / floor,
                scene_geoms=scenes[r.case].model.ngeom,
                avatar_geoms=scenes[r.case].avatar.ngeom,
            )
        )
    return out


def floor_markdown(floors: Sequence[Floor]) -> str:
    head = (
        "| case | method | kinematics [us] | Jacobians [us] | scene kinematics [us] (geoms) "
        "| scene kinematics, sleeping statics [us] | passes | Jacobian passes "
        "| solver iterations | floor [ms] | wall [ms] | wall / floor |"
    )
    lines = [head, "|" + "---|" * 12]
    for f in floors:
        lines.append(
            f"| {f.case} | {f.method} | {f.kin_s * 1e6:.2f} | {f.jac_s * 1e6:.2f} | {f.kin_scene_s * 1e6:.2f} "
            f"({f.scene_geoms} vs {f.avatar_geoms}) | {f.kin_scene_sleep_s * 1e6:.2f} "
            f"| {f.evaluations} | {f.jacobian_evaluations} | {f.iterations} "
            f"| {f.floor_s * 1e3:.3f} | {_ms(f.wall_s)} | {f.overhead:.0f}x |"
        )
    return "\n".join(lines) + "\n"


# --- scaling fits ---------------------------------------------------------------------------------------------


def fit_exponent(counts: Sequence[float], times: Sequence[float]) -> float:
    """The slope k of log t = k log n + c, least squares: time grows as n^k."""
    x, y = np.log(np.asarray(counts, float)), np.log(np.asarray(times, float))
    if len(x) < 2:
        return math.nan
    return float(np.polyfit(x, y, 1)[0])


@dataclass(frozen=True)
class SweepPoint:
    level: str
    obstacle_spheres: int
    build_s: float
    method: str
    times_s: tuple[float, ...]
    rounds: int
    constraints: int
    detect_s_per_round: float
    objective: float
    min_clearance_m: float | None
    status: str
    flags: tuple[str, ...] = field(default_factory=tuple)
    # The same method on nearby copies of the level (targets moved 0.5 mm), one run each; empty if not run.
    nearby_times_s: tuple[float, ...] = ()
    nearby_rounds: tuple[int, ...] = ()
    nearby_objectives: tuple[float, ...] = ()

    @property
    def median_s(self) -> float:
        return statistics.median(self.times_s)

    @property
    def nearby_median_s(self) -> float | None:
        return statistics.median(self.nearby_times_s) if self.nearby_times_s else None

    def to_dict(self) -> dict:
        return {**asdict(self), "median_s": self.median_s, "nearby_median_s": self.nearby_median_s}


# --- peers: settings sweep ------------------------------------------------------------------------------------

#: Settings tried for each peer; the best (no flag on the most cases, then the least total time) is benchmarked.
PEER_SETTINGS: dict[str, list[dict]] = {
    "drake-snopt": [{"start": s, "influence_m": d} for s in ("neutral", "seed") for d in (0.01, 0.02, 0.05, 0.1)],
    "drake-ipopt": [{"start": s, "influence_m": d} for s in ("neutral", "seed") for d in (0.02, 0.05, 0.1)],
    # From the seed, which already reaches the target, dm_control has nothing left to do: neutral only.
    "dm_control": [{"start": "neutral"}],
    "mink": [{"start": "neutral", "detection_m": d, "gain": g} for d in (0.05, 0.1) for g in (0.1, 0.3, 1.0)],
}


#: The settings the last full sweep chose (docs/bench.md), for ``posture bench --peers --no-peer-sweep``.
PEER_CHOSEN: dict[str, dict] = {
    "drake-snopt": {"start": "neutral", "influence_m": 0.05},
    "drake-ipopt": {"start": "neutral", "influence_m": 0.05},
    "dm_control": {"start": "neutral"},
    "mink": {"start": "neutral", "detection_m": 0.05, "gain": 0.3},
}


def chosen_peers() -> list[Method]:
    """The peers at the settings of :data:`PEER_CHOSEN`, without a new sweep."""
    return [peer_method(peer, **settings) for peer, settings in PEER_CHOSEN.items()]


def choose_peer_settings(
    scenes: dict[str, Scene], progress: Callable[[str], None] | None = None
) -> tuple[list[Method], list[Row]]:
    """One timed run of every peer setting on every case; returns the best setting of each peer, and the runs."""
    chosen, all_rows = [], []
    for peer, settings in PEER_SETTINGS.items():
        methods = [peer_method(peer, **s) for s in settings]
        rows = run_bench(scenes, methods, repeats=1, slow_s=math.inf, progress=progress)
        all_rows += rows

        def score(m: Method, rows: list[Row] = rows) -> tuple[int, float]:
            mine = [r for r in rows if r.method == m.name]
            bad = sum(1 for r in mine if r.error or [f for f in r.flags if f != "collides (no avoidance)"])
            return bad, sum(r.median_s for r in mine if r.times_s) or math.inf

        chosen.append(min(methods, key=score))
    return chosen, all_rows


# --- the scaling sweep ----------------------------------------------------------------------------------------

MESHES_DIR = Path(__file__).resolve().parent.parent / "models" / "meshes"

#: Sweep-only objects beyond case 2: mesh, placement [m], Euler angles [deg], base shell radius [m].
SWEEP_EXTRAS = (
    ("console", "console.stl", (-0.10, -0.42, -0.35), (0.0, 0.0, 0.0), 0.03),
    ("door_panel", "door_panel.stl", (0.15, 0.45, -0.25), (0.0, 0.0, 0.0), 0.03),
    ("pedals", "pedals.stl", (0.80, 0.0, -0.20), (0.0, 0.0, 0.0), 0.01),
    ("roof_liner", "roof_liner.stl", (0.20, 0.0, 0.95), (0.0, 0.0, 0.0), 0.03),
)

#: Sweep levels: (label, objects, shell-radius scale). "case 1" and "case 2" are the paper's scenes.
SWEEP_LEVELS = (
    ("case 1", "wheel", 1.0),
    ("case 2", "case2", 1.0),
    ("cab x1", "cab", 1.0),
    ("cab x0.6", "cab", 0.6),
    ("cab x0.4", "cab", 0.4),
    ("cab x0.27", "cab", 0.27),
)


def sweep_scene(objects: str, scale: float) -> Scene:
    """The cab of case 2 (``case2``), with the sweep extras (``cab``), or the wheel alone (``wheel``), every
    object shelled at ``scale`` times its case radius; the target is case 2's."""
    from harness.cases import load_source
    from harness.scene import SceneObject, build_scene
    from sphere_gen import cached_spheres, load_mesh

    source = load_source("cab-full")
    entries = [
        (o["name"], o["mesh"], o["pos"], o["euler_deg"], o["spheres"]["radius"], o["avoid"]) for o in source.objects
    ]
    if objects == "wheel":
        entries = [e for e in entries if e[0] == "wheel" or not e[5]]
    if objects == "cab":
        entries += [(n, MESHES_DIR / f, p, e, r, True) for n, f, p, e, r in SWEEP_EXTRAS]
    built = []
    for name, mesh_path, pos, euler, radius, avoid in entries:
        mesh = load_mesh(mesh_path)
        spheres = cached_spheres(mesh, "shell", radius=float(radius) * scale) if avoid else None
        if spheres is None:
            from sphere_gen import Spheres

            spheres = Spheres(np.zeros((0, 3)), np.zeros(0))
        built.append(
            SceneObject(name=name, spheres=spheres, pos=tuple(pos), euler_deg=tuple(euler), mesh=mesh, avoid=avoid)
        )
    return build_scene(built, source.targets, name=f"sweep-{objects}-{scale:g}")


def run_sweep(
    levels=SWEEP_LEVELS,
    *,
    repeats: int = 5,
    basic_limit_s: float = 60.0,
    copies: int = 5,
    progress: Callable[[str], None] | None = None,
) -> list[SweepPoint]:
    """Multi-run (with and without the contact look-ahead) at every level, basic until one of its runs passes
    ``basic_limit_s``; medians of ``repeats`` interleaved runs (one timed run, its warm-up, where a run takes over
    5 s). Each level is one problem and so one path; multi-run also runs on ``copies`` nearby copies of each level
    (targets moved 0.5 mm, :func:`run_nearby`), whose median shows the trend that one path can hide."""
    points = []
    basic_on = True
    for label, objects, scale in levels:
        t0 = time.perf_counter()
        scene = sweep_scene(objects, scale)
        build = time.perf_counter() - t0
        methods = [METHOD_VARIANTS["multi-run"], METHOD_VARIANTS["multi-run paper"]]
        methods += [METHOD_VARIANTS["basic"]] if basic_on else []
        rows = run_bench({label: scene}, methods, repeats=repeats, slow_s=5.0, slow_repeats=1, time_slow_warmup=True)
        by_name = {m.name: m for m in methods}
        for r in rows:
            near: NearbyRow | None = None
            if copies and by_name[r.method].options is not None and by_name[r.method].options.method == "multi-run":
                near = run_nearby({label: scene}, by_name[r.method].options, instances=copies)[0]
            points.append(
                SweepPoint(
                    level=label,
                    obstacle_spheres=len(scene.obstacles),
                    build_s=build,
                    method=r.method,
                    times_s=r.times_s,
                    rounds=r.rounds,
                    constraints=r.constraints,
                    detect_s_per_round=r.detect_time_s / max(1, r.rounds),
                    objective=r.objective,
                    min_clearance_m=r.min_clearance_m,
                    status=r.status,
                    flags=r.flags,
                    nearby_times_s=near.times_s if near else (),
                    nearby_rounds=near.rounds if near else (),
                    nearby_objectives=near.objectives if near else (),
                )
            )
            if r.method == "basic" and r.times_s and max(r.times_s) > basic_limit_s:
                basic_on = False
        if progress:
            progress(
                f"{label}: {len(scene.obstacles)} spheres, built in {build:.1f} s; "
                + ", ".join(
                    f"{p.method} {p.median_s:.3f} s"
                    + (f" (copies {p.nearby_median_s:.3f} s)" if p.nearby_median_s is not None else "")
                    for p in points
                    if p.level == label
                )
            )
    return points


def sweep_exponents(points: Sequence[SweepPoint], nearby: bool = False) -> dict[str, float]:
    """The growth exponent k (time ~ spheres^k) of each method over the sweep: of the levels' own medians, or
    (``nearby``) of the medians over their nearby copies, for the methods that ran them at every level."""
    out = {}
    for method in dict.fromkeys(p.method for p in points):
        mine = [p for p in points if p.method == method]
        if nearby:
            if any(p.nearby_median_s is None for p in mine):
                continue
            out[method] = fit_exponent([p.obstacle_spheres for p in mine], [p.nearby_median_s for p in mine])
        else:
            out[method] = fit_exponent([p.obstacle_spheres for p in mine], [p.median_s for p in mine])
    return out


def _nearby_cells(p: SweepPoint) -> str:
    if not p.nearby_times_s:
        return "- | - | - | -"
    t = np.asarray(p.nearby_times_s)
    rounds = np.asarray(p.nearby_rounds)
    return (
        f"{p.nearby_median_s:.4f} ({len(t)}) | {np.percentile(t, 10):.4f}-{np.percentile(t, 90):.4f} "
        f"| {statistics.median(rounds):g} ({rounds.min()}-{rounds.max()}) "
        f"| {statistics.median(p.nearby_objectives):.5f}"
    )


def sweep_markdown(points: Sequence[SweepPoint]) -> str:
    lines = [
        "| level | obstacle spheres | scene build [s] | method | median [s] | runs | rounds | final constraints "
        "| detection per round [ms] | objective | min clearance [mm] | flags "
        "| copies: median [s] (n) | copies: p10-p90 [s] | copies: rounds | copies: objective |",
        "|" + "---|" * 16,
    ]
    for p in points:
        lines.append(
            f"| {p.level} | {p.obstacle_spheres} | {p.build_s:.2f} | {p.method} | {p.median_s:.4f} | {len(p.times_s)} "
            f"| {p.rounds} | {p.constraints} | {p.detect_s_per_round * 1e3:.3f} | {p.objective:.5f} "
            f"| {_mm(p.min_clearance_m)} | {', '.join(p.flags) or 'ok'} | {_nearby_cells(p)} |"
        )
    exps, near = sweep_exponents(points), sweep_exponents(points, nearby=True)
    lines.append("")
    lines += [
        f"- {m}: time grows as spheres^{k:.2f} (least-squares fit on log-log)"
        + (f"; over the nearby copies' medians, spheres^{near[m]:.2f}" if m in near else "")
        for m, k in exps.items()
    ]
    by = {(p.level, p.method): p for p in points}
    if ("case 1", "basic") in by and ("case 2", "basic") in by:

        def growth(m: str) -> float:
            return by["case 2", m].median_s / by["case 1", m].median_s

        lines.append(
            f"- case 1 -> case 2 (27x spheres): basic x{growth('basic'):.1f}, "
            f"multi-run x{growth('multi-run'):.1f} (paper: 118.8 and 5.2)"
        )
    finest = max(points, key=lambda p: p.obstacle_spheres).level
    for m in near:
        if ("case 2", m) in by and (finest, m) in by:
            a, b = by["case 2", m], by[finest, m]
            lines.append(
                f"- {m}, {finest} ({b.obstacle_spheres} spheres) against case 2 ({a.obstacle_spheres}): "
                f"x{b.nearby_median_s / a.nearby_median_s:.1f} over the nearby copies' medians, "
                f"x{b.median_s / a.median_s:.1f} on the levels themselves"
            )
    return "\n".join(lines) + "\n"


def plot_sweep(points: Sequence[SweepPoint], path: Path) -> Path:
    """Log-log plot of time against obstacle spheres, one colour per method, with the fitted exponents: the
    median over each level's nearby copies (p10-p90 band) where they were run, the level's own path as dots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    exps, near = sweep_exponents(points), sweep_exponents(points, nearby=True)
    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=120)
    for method in exps:
        mine = [p for p in points if p.method == method]
        n = [p.obstacle_spheres for p in mine]
        if method in near:
            (line,) = ax.loglog(
                n, [p.nearby_median_s for p in mine], "s-", label=f"{method}, copies' median (~ n^{near[method]:.2f})"
            )
            lo = [np.percentile(p.nearby_times_s, 10) for p in mine]
            hi = [np.percentile(p.nearby_times_s, 90) for p in mine]
            ax.fill_between(n, lo, hi, alpha=0.15, color=line.get_color())
            ax.loglog(
                n,
                [p.median_s for p in mine],
                "o:",
                color=line.get_color(),
                alpha=0.6,
                markersize=4,
                label=f"{method}, the level itself (~ n^{exps[method]:.2f})",
            )
        else:
            (line,) = ax.loglog(n, [p.median_s for p in mine], "o-", label=f"{method} (~ n^{exps[method]:.2f})")
            ax.fill_between(
                n, [min(p.times_s) for p in mine], [max(p.times_s) for p in mine], alpha=0.2, color=line.get_color()
            )
    ax.set_xlabel("obstacle spheres")
    ax.set_ylabel("time to posture [s]")
    ax.set_title("Scaling with obstacle spheres (16 body spheres)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


# --- body-sphere fidelity -------------------------------------------------------------------------------------


def _capsule_segments(model: mujoco.MjModel) -> dict[str, tuple[np.ndarray, np.ndarray, float]]:
    """Each body's visual capsule as (proximal end, distal end, radius), body frame [m]."""
    out = {}
    for g in range(model.ngeom):
        name = model.geom(g).name or ""
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_CAPSULE or not name.endswith("_visual"):
            continue
        axis = np.zeros(3)
        mujoco.mju_rotVecQuat(axis, np.array([0.0, 0.0, 1.0]), model.geom_quat[g])
        half = axis * model.geom_size[g, 1]
        a, b = model.geom_pos[g] - half, model.geom_pos[g] + half
        if np.linalg.norm(b) < np.linalg.norm(a):  # end a is the proximal one (nearer the body's joint)
            a, b = b, a
        out[model.body(int(model.geom_bodyid[g])).name] = (a, b, float(model.geom_size[g, 0]))
    return out


def _allocate(total: int, lengths: dict[str, float], minimum: int = 1) -> dict[str, int]:
    """``total`` spheres over the capsules in proportion to their lengths, at least ``minimum`` each
    (largest remainder)."""
    names = list(lengths)
    if total < minimum * len(names):
        raise ValueError(f"{total} spheres cannot give each of {len(names)} capsules {minimum}")
    free = total - minimum * len(names)
    weight = np.array([lengths[n] for n in names])
    share = free * weight / weight.sum()
    n = np.floor(share).astype(int)
    for i in np.argsort(-(share - n))[: free - n.sum()]:
        n[i] += 1
    return {name: minimum + int(k) for name, k in zip(names, n, strict=True)}


def respherer(scene: Scene, count: int) -> Callable[[mujoco.MjSpec], None]:
    """An edit that replaces the body spheres with ``count`` spheres spaced along the limb and trunk capsules.

    Each sphere-carrying body with a visual capsule gets spheres of the capsule's radius, evenly spaced from end
    to end (one at the middle if it gets one), in the group of the spheres it had; a body without a capsule
    (the head) keeps its spheres, which count toward ``count``. On the hands the capsule is cut where the stock
    spheres end, so the fingertip stays free to touch a target.
    """
    m = scene.avatar
    caps = _capsule_segments(m)
    groups: dict[str, str] = {}
    kept = 0
    for g in range(m.ngeom):
        name = m.geom(g).name or ""
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE and "_sphere_" in name and m.geom_contype[g]:
            b = m.body(int(m.geom_bodyid[g])).name
            if b in caps:
                groups[b] = name.rsplit("_sphere_", 1)[0]
            else:
                kept += 1
    # On a body that carries an end-effector site, the spheres stop where the stock ones stop: a sphere around
    # the fingertip would keep it from ever touching a target on an obstacle's surface.
    reach: dict[str, float] = {}
    for g in range(m.ngeom):
        name = m.geom(g).name or ""
        b = m.body(int(m.geom_bodyid[g])).name
        if b in groups and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE and "_sphere_" in name:
            a, c, _ = caps[b]
            axis = (c - a) / np.linalg.norm(c - a)
            reach[b] = max(reach.get(b, 0.0), float((m.geom_pos[g] - a) @ axis + m.geom_size[g, 0]))
    site_bodies = {m.body(int(m.site_bodyid[i])).name for i in range(m.nsite)}
    for b in [b for b in groups if b in site_bodies]:
        a, c, r = caps[b]
        axis = (c - a) / np.linalg.norm(c - a)
        caps[b] = (a, a + axis * max(0.0, min(reach[b] - r, float(np.linalg.norm(c - a)))), r)
    lengths = {b: float(np.linalg.norm(caps[b][1] - caps[b][0])) + 2 * caps[b][2] for b in groups}
    alloc = _allocate(count - kept, lengths)

    def edit(spec: mujoco.MjSpec) -> None:
        taken: dict[str, int] = {}
        for geom in list(spec.geoms):
            if geom.type == mujoco.mjtGeom.mjGEOM_SPHERE and "_sphere_" in geom.name and geom.parent.name in groups:
                template = geom
                spec.delete(geom)
        for b, n in alloc.items():
            a, c, r = caps[b]
            body = spec.body(b)
            group = groups[b]
            for t in [0.5] if n == 1 else np.linspace(0.0, 1.0, n):
                k = taken.get(group, 100)  # new names start at 100, clear of the kept ones
                taken[group] = k + 1
                body.add_geom(
                    name=f"{group}_sphere_{k}",
                    type=mujoco.mjtGeom.mjGEOM_SPHERE,
                    size=[r, 0, 0],
                    pos=list(a + t * (c - a)),
                    contype=template.contype,
                    conaffinity=template.conaffinity,
                    group=template.group,
                    rgba=list(template.rgba),
                    mass=0,
                )

    return edit


def with_body_spheres(scene: Scene, count: int) -> Scene:
    """``scene`` with the avatar's body spheres replaced by ``count`` spheres along its capsules (both models)."""
    from harness.avatar import build_avatar

    edit = respherer(scene, count)
    avatar_spec = build_avatar(scene.stature_m)
    edit(avatar_spec)
    spec = scene.spec.copy()
    edit(spec)
    model = spec.compile()
    names = [scene.model.geom(int(g)).name for g in scene.obstacle_geoms]
    geoms = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in names], dtype=np.int64)
    return replace(scene, avatar=avatar_spec.compile(), spec=spec, model=model, obstacle_geoms=geoms)


@dataclass(frozen=True)
class FidelityRow:
    case: str
    body_spheres: int
    self_pairs: int
    method: str
    times_s: tuple[float, ...]
    rounds: int
    constraints: int
    objective: float
    min_clearance_m: float | None
    status: str
    exact_depth_m: float
    exact_min_distance_m: float | None
    exact_pairs: int
    flags: tuple[str, ...] = ()
    mesh_depth_m: float = math.nan  # capsules against the objects' own meshes, contact at the targets left out

    @property
    def median_s(self) -> float:
        return statistics.median(self.times_s) if self.times_s else math.nan

    def to_dict(self) -> dict:
        return {**asdict(self), "median_s": self.median_s}


def run_fidelity(
    cases: Sequence[str] = ("cab-wheel", "cab-full", "torus-knot"),
    counts: Sequence[int] = (16, 32, 64),
    *,
    repeats: int = 5,
    progress: Callable[[str], None] | None = None,
) -> list[FidelityRow]:
    """Multi-run with 16, 32 and 64 body spheres (along the capsules), and the stock avatar; time and the exact
    penetration of the final posture's capsules, into the convex parts and into the meshes."""
    from harness.cases import load_source
    from harness.exact import exact_penetration, mesh_penetration

    rows = []
    for case in cases:
        base = load_source(case).build()
        variants = {"stock": base} | {str(n): with_body_spheres(base, n) for n in counts}
        scenes = {f"{case} / {k}": s for k, s in variants.items()}
        bench_rows = run_bench(scenes, [METHOD_VARIANTS["multi-run"]], repeats=repeats)
        for (label, scene), r in zip(scenes.items(), bench_rows, strict=True):
            body = scene.body_model()
            solve = METHOD_VARIANTS["multi-run"].prepare(scene)
            p = solve()
            q = dict(zip(body.joint_names, p.q, strict=True))
            exact = exact_penetration(scene, q)
            rows.append(
                FidelityRow(
                    case=case,
                    body_spheres=len(body.sphere_geoms),
                    self_pairs=len(body.self_pairs),
                    method=label.split(" / ")[1],
                    times_s=r.times_s,
                    rounds=r.rounds,
                    constraints=r.constraints,
                    objective=r.objective,
                    min_clearance_m=r.min_clearance_m,
                    status=r.status,
                    exact_depth_m=exact.max_depth_m,
                    exact_min_distance_m=exact.min_distance_m,
                    exact_pairs=len(exact.pairs),
                    flags=r.flags,
                    mesh_depth_m=mesh_penetration(scene, q).max_depth_m,
                )
            )
        if progress:
            progress(
                f"fidelity {case}: "
                + ", ".join(f"{x.method} {x.median_s * 1e3:.1f} ms" for x in rows if x.case == case)
            )
    return rows


def fidelity_markdown(rows: Sequence[FidelityRow]) -> str:
    lines = [
        "| case | avatar | body spheres | self pairs | median [ms] | runs | rounds | final constraints | objective "
        "| min sphere clearance [mm] | exact penetration [mm] | exact overlapping pairs | exact min distance [mm] "
        "| mesh penetration [mm] | status |",
        "|" + "---|" * 15,
    ]
    for r in rows:
        lines.append(
            f"| {r.case} | {r.method} | {r.body_spheres} | {r.self_pairs} | {_ms(r.median_s)} | {len(r.times_s)} "
            f"| {r.rounds} | {r.constraints} | {r.objective:.5f} | {_mm(r.min_clearance_m)} "
            f"| {r.exact_depth_m * 1e3:.2f} | {r.exact_pairs} | {_mm(r.exact_min_distance_m)} "
            f"| {r.mesh_depth_m * 1e3:.2f} | {r.status} |"
        )
    return "\n".join(lines) + "\n"


# --- path sensitivity: nearby problems ------------------------------------------------------------------------


@dataclass(frozen=True)
class NearbyRow:
    """One case's multi-run results over ``instances`` copies whose targets moved by ``offset_m``."""

    case: str
    offset_m: float
    instances: int
    times_s: tuple[float, ...]
    rounds: tuple[int, ...]
    constraints: tuple[int, ...]
    objectives: tuple[float, ...]
    statuses: tuple[str, ...]

    def to_dict(self) -> dict:
        return asdict(self)


def nearby_scenes(scene: Scene, count: int, offset_m: float, seed: int = 0) -> list[Scene]:
    """``count`` copies of ``scene`` with each target moved by ``offset_m`` [m] in a random direction (seeded)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        moved = []
        for t in scene.targets:
            u = rng.normal(size=3)
            moved.append(Target(t.site, tuple(np.asarray(t.point) + offset_m * u / np.linalg.norm(u))))
        out.append(scene.with_targets(moved))
    return out


def run_nearby(
    scenes: dict[str, Scene],
    options: AvoidanceOptions = AvoidanceOptions(),
    *,
    instances: int = 20,
    offset_m: float = 5e-4,
    progress: Callable[[str], None] | None = None,
) -> list[NearbyRow]:
    """Multi-run on nearby copies of each case (targets moved by ``offset_m``, less than the 1 mm target tolerance,
    so the same problem as far as the paper's definition goes): how much the one-path figures of the main table
    depend on the path. One run per copy, after a warm-up on the case itself."""
    rows = []
    for case, scene in scenes.items():
        solve_scene(scene, options)  # warm-up
        results = []
        for k, s in enumerate(nearby_scenes(scene, instances, offset_m)):
            results.append(solve_scene(s, options))
            if progress and (k + 1) % 10 == 0:
                progress(f"nearby {case}: {k + 1} of {instances}")
        rows.append(
            NearbyRow(
                case=case,
                offset_m=offset_m,
                instances=instances,
                times_s=tuple(r.runtime_s for r in results),
                rounds=tuple(r.rounds for r in results),
                constraints=tuple(r.constraints_final for r in results),
                objectives=tuple(r.objective for r in results),
                statuses=tuple(r.status for r in results),
            )
        )
    return rows


def nearby_markdown(rows: Sequence[NearbyRow]) -> str:
    lines = [
        "| case | copies | target offset [mm] | time median [ms] | p10 | p90 | max | rounds median | rounds range "
        "| final constraints median | objective min | objective median | objective max | converged |",
        "|" + "---|" * 14,
    ]
    for r in rows:
        t = np.asarray(r.times_s) * 1e3
        obj = np.asarray(r.objectives)
        lines.append(
            f"| {r.case} | {r.instances} | {r.offset_m * 1e3:g} | {np.median(t):.1f} | {np.percentile(t, 10):.1f} "
            f"| {np.percentile(t, 90):.1f} | {t.max():.1f} | {statistics.median(r.rounds):g} "
            f"| {min(r.rounds)}-{max(r.rounds)} | {statistics.median(r.constraints):g} | {obj.min():.5f} "
            f"| {np.median(obj):.5f} | {obj.max():.5f} | {r.statuses.count('converged')} of {r.instances} |"
        )
    return "\n".join(lines) + "\n"
