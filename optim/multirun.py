"""Collision-avoiding posture prediction: the paper's basic method and its multi-run method (Figure 6).

- ``none``: targets and limits only (self-avoidance as configured); the reference that shows avoidance is needed.
- ``basic``: every body-obstacle sphere pair is a constraint, in one solve.
- ``multi-run``: round 0 has no obstacle constraints; after each round MuJoCo's contact detection finds the
  colliding pairs at the new posture, the new ones join the active set, and the problem is solved again,
  warm-started, until a round adds nothing. Pairs only accumulate, so the loop ends; ``max_rounds`` caps it.

Self-avoidance pairs are either all active from round 0 (as in the paper), activated round by round in the same
way as obstacle pairs (``self_avoidance="multi-run"``, beyond the paper), or off. By default they follow the
method: round by round for multi-run, all at once for basic and none.

Whatever the method, the final posture is checked against every obstacle sphere and every self-avoidance pair.
When the targets cannot be met (SLSQP reports incompatible constraints, or ends off the targets), the loop goes on
in a second phase that minimises the distance to the targets under the same constraints, and the status is
``infeasible`` with that closest posture.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from optim.clearance import pair_clearance, self_clearance, unavoidable_pairs
from optim.detection import ContactDetector, Contacts
from optim.events import Observer, RoundEvent, RunInfo
from optim.problem import PostureProblem
from optim.result import Result, RoundRecord, TargetResult
from optim.seed import reach_seed
from optim.solver import SolveOutcome, SolverOptions, single_threaded_blas, solve

__all__ = ["AvoidanceOptions", "METHODS", "predict"]

METHODS = ("none", "basic", "multi-run")
SELF_MODES = ("all", "multi-run", "off")


@dataclass(frozen=True)
class AvoidanceOptions:
    """How collisions are avoided.

    Attributes:
        method: ``none``, ``basic`` or ``multi-run``.
        max_rounds: the most optimiser runs multi-run may make (round 0 included).
        margin_m: detection look-ahead [m]: pairs closer than this are activated too, before they overlap.
        contact_lookahead: beyond the paper: for each body sphere found colliding, also activate the obstacle
            spheres closer than this fraction of its radius, and no further than their own radius (surfaces
            apart) [1]. A sphere pushed out of the obstacle spheres it hit slides along the surface into their
            neighbours, which the next round would find; taking them now saves rounds. Measured on 20 copies of
            each paper case with the targets moved 0.5 mm: 0.5 took case 2 from a median of 8.5 rounds (3-16)
            to 3 (3-7), 257 -> 67 ms, with the median objective 0.1277 -> 0.1250; cases 1 and 3 kept their 2
            rounds and times (docs/bench.md). The bound by the obstacle sphere's radius keeps it to about the
            first ring of neighbours on finely shelled objects (100,000 spheres: median 0.54 s, against 3.8 s
            without the bound and 0.72 s without the look-ahead). 0 is the paper's method.
        warm_start: start each round from the previous round's posture. Off by default: every round then starts
            from the seed posture (a cold start), which measured faster on all three paper cases (cab-wheel 21 vs
            33 ms, cab-full 250 vs 1417 ms, torus-knot 38 vs 935 ms, medians of 5): the previous round's posture
            lies deep inside the newly activated pairs, and SLSQP needs many more iterations to climb out.
        seed: start round 0 from a weighted differential-IK walk to the targets (:func:`optim.seed.reach_seed`),
            not from the neutral posture itself, where SLSQP's first step often lands in a far, poor basin.
        self_avoidance: ``all`` pairs from round 0, ``multi-run`` activation, or ``off``. The default follows the
            method: ``multi-run`` for multi-run (measured 1.7-11x faster on the paper's three cases, with the same
            objectives, since none of them needs a self pair), ``all`` for basic and none (one solve).
        tol_m: overlap below this depth counts as touching, not colliding [m].
        solver: the solver backend and its settings.
    """

    method: str = "multi-run"
    max_rounds: int = 20
    margin_m: float = 0.0
    contact_lookahead: float = 0.5
    warm_start: bool = False
    seed: bool = True
    self_avoidance: str | None = None
    tol_m: float = 1e-6
    solver: SolverOptions = field(default_factory=SolverOptions)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"unknown method {self.method!r}; choose one of {', '.join(METHODS)}")
        if self.self_avoidance is None:
            object.__setattr__(self, "self_avoidance", "multi-run" if self.method == "multi-run" else "all")
        if self.self_avoidance not in SELF_MODES:
            raise ValueError(f"unknown self_avoidance {self.self_avoidance!r}; choose one of {', '.join(SELF_MODES)}")
        if self.max_rounds < 1:
            raise ValueError(f"max_rounds must be at least 1, got {self.max_rounds}")
        if not (self.margin_m >= 0 and np.isfinite(self.margin_m)):
            raise ValueError(f"margin_m must be a finite number >= 0 [m], got {self.margin_m}")
        if not (self.contact_lookahead >= 0 and np.isfinite(self.contact_lookahead)):
            raise ValueError(f"contact_lookahead must be a finite number >= 0, got {self.contact_lookahead}")

    def detects(self, n_obstacles: int) -> bool:
        """Whether a run needs contact detection between rounds (obstacle pairs, self pairs, or both)."""
        return (self.method == "multi-run" and n_obstacles > 0) or self.self_avoidance == "multi-run"


def _pair_key(pairs: np.ndarray) -> np.ndarray:
    """Rows of two small non-negative ints as one int64 each, for set operations on pair arrays."""
    return pairs[:, 0].astype(np.int64) * (1 << 32) + pairs[:, 1]


def _union(active: np.ndarray, new: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Append to ``active`` the rows of ``new`` it lacks; return (union, rows actually added)."""
    if len(new) == 0:
        return active, new.reshape(0, 2)
    new = np.unique(new, axis=0)
    if len(active):
        new = new[~np.isin(_pair_key(new), _pair_key(active))]
    return np.concatenate([active, new]).astype(np.int64), new.astype(np.int64)


def _reaches(problem: PostureProblem, q: np.ndarray) -> bool:
    return bool(np.all(problem.target_errors(q) <= problem.eps))


def _chain(first: SolveOutcome, second: SolveOutcome, message: str) -> SolveOutcome:
    """Two solves of one round as one outcome: the second's posture, both runs' counts and times."""
    return SolveOutcome(
        q=second.q,
        success=second.success,
        message=message,
        iterations=first.iterations + second.iterations,
        evaluations=first.evaluations + second.evaluations,
        jacobian_evaluations=first.jacobian_evaluations + second.jacobian_evaluations,
        time_s=first.time_s + second.time_s,
    )


def _lookahead(problem: PostureProblem, q: np.ndarray, found: np.ndarray, fraction: float) -> np.ndarray:
    """(body sphere, obstacle sphere) pairs closer than ``fraction`` of the body sphere's radius, and no further
    apart than the obstacle sphere's own radius, for the body spheres in ``found`` (pairs that collide at ``q``).

    The second bound keeps the look-ahead to about the first ring of neighbours (shelling spaces spheres about
    1.15 radii apart) on finely shelled objects; without it, 100,000-sphere scenes measured 5x slower.
    """
    spheres = np.unique(found[:, 0])
    radii = problem.body.sphere_radii[spheres]
    k, o, gap = problem.obstacles.near(problem.sphere_positions(q)[spheres], radii, fraction * radii)
    keep = gap < problem.obstacles.radii[o]
    return np.stack([spheres[k[keep]], o[keep]], axis=1).astype(np.int64)


def _drop(pairs: np.ndarray, excluded: np.ndarray) -> np.ndarray:
    if len(pairs) == 0 or len(excluded) == 0:
        return pairs
    return pairs[~np.isin(_pair_key(pairs), _pair_key(excluded))]


def predict(
    problem: PostureProblem,
    detector: ContactDetector | None = None,
    options: AvoidanceOptions = AvoidanceOptions(),
    **kwargs,
) -> Result:
    """Predict a posture for ``problem`` with the chosen avoidance method (see :func:`_predict` for arguments)."""
    with single_threaded_blas():
        return _predict(problem, detector, options, **kwargs)


def _predict(
    problem: PostureProblem,
    detector: ContactDetector | None = None,
    options: AvoidanceOptions = AvoidanceOptions(),
    *,
    case: str | None = None,
    observers: Sequence[Observer] = (),
    config: dict | None = None,
    q0: np.ndarray | None = None,
) -> Result:
    """Predict a posture for ``problem`` with the chosen avoidance method.

    Args:
        problem: the posture problem; its obstacle spheres are the scene's.
        detector: MuJoCo contact detection on the full scene; needed by ``multi-run`` with obstacles. Without
            obstacles, self-avoidance by rounds detects on the avatar model itself when none is given.
        options: the method and its settings.
        case: a name recorded in the result.
        observers: told about the run and each round (logging); they do not change it, and their time is not
            counted in ``runtime_s``.
        config: the configuration to hand the observers (recorded in logs).
        q0: the starting posture (default: neutral).
    """
    body = problem.body
    obstacles = problem.obstacles
    n_obs, n_sph = len(obstacles), len(body.sphere_geoms)
    if detector is None and options.method == "multi-run" and n_obs:
        raise ValueError("multi-run with obstacles needs a detector on the full scene (harness Scene.detector())")
    if detector is None and options.self_avoidance == "multi-run":
        detector = ContactDetector(body.model, body.sphere_names, [])

    t_setup = time.perf_counter()
    neutral_pos = problem.sphere_positions(body.neutral)
    excluded = unavoidable_pairs(body, neutral_pos, obstacles)
    setup_time = time.perf_counter() - t_setup

    info = RunInfo(
        method=options.method,
        joint_names=body.joint_names,
        sphere_names=body.sphere_names,
        sphere_radii=body.sphere_radii,
        obstacle_centers=obstacles.centers,
        obstacle_radii=obstacles.radii,
        obstacle_object=obstacles.object_index,
        object_names=obstacles.object_names,
        targets=problem.targets,
        config={"options": asdict(options), **(config or {})},
    )
    for ob in observers:
        ob.start(info)

    empty = np.zeros((0, 2), dtype=np.int64)
    active = empty
    if options.method == "basic" and n_obs:
        s, o = np.meshgrid(np.arange(n_sph), np.arange(n_obs), indexing="ij")
        active = _drop(np.stack([s.ravel(), o.ravel()], axis=1), excluded)
    self_active = body.self_pairs if options.self_avoidance == "all" else empty
    problem.reach_mode = False
    problem.set_obstacle_pairs(active)
    problem.set_self_pairs(self_active)

    detect_obstacles = options.method == "multi-run" and n_obs > 0
    detect_self = options.self_avoidance == "multi-run"
    records: list[RoundRecord] = []
    new, new_self = empty, empty
    status, message = "converged", ""
    runtime = setup_time
    q = np.array(body.neutral if q0 is None else q0, dtype=float)
    if options.seed:
        t0 = time.perf_counter()
        q = reach_seed(problem, q)
        runtime += time.perf_counter() - t0
    first_start = q.copy()
    phase = "reach targets"
    rounds_cap = options.max_rounds if (detect_obstacles or detect_self) else 1
    r = 0
    while True:
        start = q if options.warm_start else first_start
        out = solve(problem, start, options.solver)
        if not out.success and options.warm_start and r > 0:
            # A warm start deep inside the obstacles can stall SLSQP (iteration limit); the round's cold start,
            # from the seed posture, is the fallback.
            cold = solve(problem, first_start, options.solver)
            if cold.success:
                out = _chain(out, cold, f"warm start failed ({out.message}); cold start: {cold.message}")
        if not problem.reach_mode and not _reaches(problem, out.q):
            # The targets cannot be met under the active constraints: look for the closest posture instead.
            phase = "closest posture"
            problem.reach_mode = True
            closest = solve(problem, out.q, options.solver)
            out = _chain(out, closest, f"targets infeasible ({out.message}); closest posture: {closest.message}")
        if problem.reach_mode and _reaches(problem, out.q):
            # The closest posture meets the targets after all: the failure was SLSQP's path, not the problem.
            # Minimise the joint displacement again from there.
            problem.reach_mode = False
            again = solve(problem, out.q, options.solver)
            if _reaches(problem, again.q):
                phase = "reach targets"
                out = _chain(out, again, f"{out.message}; targets met, re-minimised: {again.message}")
            else:
                problem.reach_mode = True
        q = out.q
        t0 = time.perf_counter()
        contacts: Contacts | None = None
        if detect_obstacles or detect_self:
            contacts = detector.detect(q, options.margin_m, options.tol_m)
        detect_time = time.perf_counter() - t0
        runtime += out.time_s + detect_time
        records.append(
            RoundRecord(
                round=r,
                new_pairs=len(new),
                active_pairs=len(active),
                solver_iterations=out.iterations,
                time_s=out.time_s + detect_time,
                objective=problem.objective.value(q),
                solve_time_s=out.time_s,
                detect_time_s=detect_time,
                evaluations=out.evaluations,
                self_pairs=len(self_active),
                new_self_pairs=len(new_self),
                contacts=0 if contacts is None else len(contacts.obstacle) + len(contacts.self),
                solver_message=out.message,
            )
        )
        if observers:
            event = RoundEvent(
                round=r,
                q=q.copy(),
                sphere_pos=problem.sphere_positions(q),
                site_pos=problem.kin.site_pos(q)[problem.target.site_rows].copy(),
                new_pairs=new,
                active_pairs=active,
                new_self_pairs=new_self,
                active_self_pairs=self_active,
                contacts=contacts,
                objective=problem.objective.value(q),
                solver_iterations=out.iterations,
                evaluations=out.evaluations,
                solve_time_s=out.time_s,
                detect_time_s=detect_time,
                solver_message=out.message,
                phase=phase,
            )
            for ob in observers:
                ob.round(event)
        r += 1
        t0 = time.perf_counter()
        added = False
        if contacts is not None:
            if detect_obstacles:
                found = contacts.obstacle
                if options.contact_lookahead > 0 and len(found):
                    found = np.concatenate([found, _lookahead(problem, q, found, options.contact_lookahead)])
                active, new = _union(active, _drop(found, excluded))
                added |= len(new) > 0
            if detect_self:
                self_active, new_self = _union(self_active, contacts.self)
                added |= len(new_self) > 0
        if added:
            problem.set_obstacle_pairs(active)
            problem.set_self_pairs(self_active)
        runtime += time.perf_counter() - t0
        if not added:
            break
        if r >= rounds_cap:
            status = "max_rounds"
            message = f"stopped after max_rounds={options.max_rounds} rounds with pairs still being added"
            break

    # --- the final check, against every pair ------------------------------------------------------------------
    t0 = time.perf_counter()
    pos = problem.sphere_positions(q)
    clear = pair_clearance(pos, body.sphere_radii, obstacles, excluded, options.tol_m)
    self_gaps = self_clearance(pos, body.sphere_radii, body.self_pairs) if len(body.self_pairs) else np.zeros(0)
    errors = problem.target_errors(q)
    verify_time = time.perf_counter() - t0
    runtime += verify_time
    n_colliding = len(clear.colliding)
    self_colliding = int(np.sum(self_gaps < -options.tol_m)) if options.self_avoidance != "off" else 0

    if status == "converged":
        problems = []
        if problem.reach_mode or np.any(errors > problem.eps):
            status = "infeasible"
            problems.append(f"targets not reachable within eps={problem.eps:g} m (closest posture returned)")
        if options.method != "none" and n_colliding:
            status = "infeasible"
            problems.append(f"{n_colliding} body-obstacle pairs still overlap")
        if self_colliding:
            status = "infeasible"
            problems.append(f"{self_colliding} self-avoidance pairs overlap")
        message = "; ".join(problems) if problems else "targets reached"
        if status == "converged" and options.method == "none" and n_colliding:
            message += f"; {n_colliding} body-obstacle pairs overlap (avoidance off)"

    lo, hi = body.lower, body.upper
    dq = np.abs(q - body.neutral)
    span = np.maximum(np.where(q >= body.neutral, hi - body.neutral, body.neutral - lo), 1e-12)
    result = Result(
        status=status,
        message=message,
        method=options.method,
        case=case,
        q={n: float(v) for n, v in zip(body.joint_names, q, strict=True)},
        objective=problem.objective.value(q),
        targets=tuple(TargetResult(t.site, t.point, float(e)) for t, e in zip(problem.targets, errors, strict=True)),
        rounds=len(records),
        constraints_final=len(active),
        constraints_possible=n_sph * n_obs,
        obstacle_spheres=n_obs,
        body_spheres=n_sph,
        min_clearance_m=clear.min_gap_m,
        runtime_s=runtime,
        per_round=tuple(records),
        self_constraints_final=len(self_active),
        self_constraints_possible=len(body.self_pairs),
        min_self_clearance_m=float(self_gaps.min()) if self_gaps.size else None,
        colliding_pairs=n_colliding,
        excluded_pairs=tuple(
            {
                "body_sphere": body.sphere_names[s],
                "obstacle_sphere": int(o),
                "object": obstacles.object_names[obstacles.object_index[o]],
            }
            for s, o in excluded
        ),
        joint_limit_violation_rad=float(max(0.0, np.max(lo - q), np.max(q - hi))),
        worst_joint_range_fraction=float(np.max(dq / span)),
        stature_m=body.stature_m,
        eps_m=problem.eps,
        extra={"setup_time_s": setup_time, "verify_time_s": verify_time, "phase": phase},
    )
    for ob in observers:
        ob.finish(result)
    return result
