"""Reach: the whole-body pre-grasp reach. Standing balance for ``reach.stand_before_s``, then the IK path (mink, with
the collision model the phase is given) through ruckig until the palm is still; done ("reached") when settled,
"reach_not_settled" / "reach_timeout" after ``reach.max_duration_s``."""

from __future__ import annotations

import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from control.ik.whole_body import rotation_error_rad
from control.kinematics import build_pin_model
from control.reach import ReachController
from models.g1.pregrasp import PreGraspTarget

from ...sim.world import World
from ..episode import Phase


class Reach(Phase):
    """``collision_world(ep)``: the controller's model of the scene (its tables and objects are what the IK avoids;
    asked for after ``look``);
    ``start_pose(ep, state)``: where the controller's odometry starts; ``targets(ep, t)``: (the commanded palm target,
    the true one); ``look(ep, t)``: called once before the IK plans, may replace the commanded target. Subclasses
    fill these in; the loop, the planning and the metrics are here."""

    name = "reach"

    def __init__(self, scn):
        self.scn, self.cfg = scn, scn.reach
        self.ctrl: ReachController | None = None
        self.target: PreGraspTarget | None = None
        self.truth_target: PreGraspTarget | None = None
        self.ik = None
        self.settle_time: float | None = None
        self.trace: list[tuple] = []
        self._looked = False
        self._pool = self._planning = None
        self.corrections = 0
        self.refused: str | None = None  # why a solved plan was not executed (``reach.max_torso_tilt_rad``)

    # -- what a reach differs in -----------------------------------------------------------------------------

    def collision_world(self, ep) -> World:
        raise NotImplementedError

    def start_pose(self, ep, state) -> tuple[float, float, float]:
        raise NotImplementedError

    def targets(self, ep, t: float) -> tuple[PreGraspTarget, PreGraspTarget]:
        raise NotImplementedError

    def look(self, ep, t: float) -> None:
        """Before planning (the target may be refined by a look here)."""

    # -- the phase -------------------------------------------------------------------------------------------

    def start(self, ep, state, t):
        self.t0 = t
        engage = getattr(ep.backend, "engage_arm_sdk", None)
        if engage is not None:  # high-level mode: the arms' rt/arm_sdk weight ramps in as the reach takes them
            engage()
        # the collision model is set when the first plan is made, after the looks (``_set_collision_model``)
        self.ctrl = ReachController(build_pin_model(), ep.world.joints, ep.plan_world.model, [], ep.dt, self.scn.ik,
                                    self.scn.balance, self.scn.smoothing)
        self._collision_set = False
        self.ctrl.reset(state, self.start_pose(ep, state))
        self.clearance = ep.clearance()
        self.target, self.truth_target = self.targets(ep, t)
        if self.truth_target is not None:
            ep.mark("pre-grasp target", self.truth_target.p_world)  # green: where the palm should end
        if not ep.sim_clock:  # a real-time robot keeps getting commands while the IK plans in a thread
            self._pool = ThreadPoolExecutor(max_workers=1)
            self._switch = sys.getswitchinterval()
            sys.setswitchinterval(0.0005)  # the 500 Hz loop gets the GIL back within a tick

    def command(self, ep, state, t):
        if self.ik is None and t - self.t0 >= self.cfg.stand_before_s:
            if not self._looked:
                self.look(ep, t)
                self._looked = True
            tg = self.target
            if tg is not None:
                ep.mark("commanded target", tg.p_world, (1.0, 0.55, 0.0, 0.8), 0.015)  # orange: the controller's
            if ep.sim_clock:  # simulated time waits for the planner: plan in line, deterministic
                self._set_collision_model(ep)
                self._execute(self.ctrl.solve_reach(tg.p_world, tg.R_world, tg.hand), t)
            elif self._planning is None:  # the model is built in the planning thread too (a compile: ~0.4 s)
                self._planning = self._pool.submit(self._solve, ep, tg)
            elif self._planning.done():
                self._execute(self._planning.result(), t)
        return self.ctrl.step(state, t)

    def _execute(self, plan, t) -> None:
        """Start a solved plan, unless its final pose folds the torso past ``reach.max_torso_tilt_rad``: then the
        robot keeps standing and the phase ends ``target_unreachable``."""
        self.ik = plan[0]
        limit = self.cfg.max_torso_tilt_rad
        if limit > 0 and plan[0].torso_tilt_rad > limit:
            self.refused = f"the plan tilts the torso {plan[0].torso_tilt_rad:.2f} rad (reach.max_torso_tilt_rad {limit})"
            return
        self.ctrl.start_path(plan, t)

    def _set_collision_model(self, ep) -> None:
        if not self._collision_set:
            world = self.collision_world(ep)
            self.ctrl.set_collision_model(world.model, [int(g) for k in ("table", "object")
                                                        for g in world.scene_geoms.get(k, [])])
            self._collision_set = True

    def _solve(self, ep, tg):
        self._set_collision_model(ep)
        return self.ctrl.solve_reach(tg.p_world, tg.R_world, tg.hand)

    def sample(self, ep, t):
        data = ep.truth_data()
        palm = ep.truth.palm(self.target.hand) if data is not None else self.ctrl.palm_estimate(self.target.hand)
        if data is not None:
            self.clearance.update(data)
        bal = self.ctrl.last_balance
        self.trace.append((t, *palm[0], *bal.cop_world, *bal.dcm_world))

    def after_tick(self, ep, t):
        if self.refused is not None:
            return "target_unreachable"
        if self.ik is not None and self.ctrl.settled(t, self.target.hand, self.cfg.settle_speed_m_s,
                                                     self.cfg.settle_hold_s):
            off = float(np.linalg.norm(self.ctrl.palm_estimate(self.target.hand)[0] - self.target.p_world))
            if self.corrections < self.cfg.max_corrections and off > self.cfg.correction_tol_m:
                self.corrections += 1  # plan again from where the robot's own estimate says the palm is
                self.ik, self._planning = None, None
                return None
            self.settle_time = t
            return "reached"
        if t - self.t0 > self.cfg.max_duration_s:
            return "reach_not_settled" if self.ik is not None else "reach_timeout"
        return None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            sys.setswitchinterval(self._switch)
            self._pool = None

    # -- results ---------------------------------------------------------------------------------------------

    def errors(self, ep) -> tuple[float, float]:
        """Palm position [m] and orientation [rad] error against the true target at the end (the controller's own
        palm estimate where the robot has no simulator); the wrong hand counts as pi."""
        if ep.truth_data() is not None:
            p, R = ep.truth.palm(self.target.hand)
        else:
            p, R = self.ctrl.palm_estimate(self.target.hand)[:2]
        pos = float(np.linalg.norm(p - self.truth_target.p_world))
        ori = float(np.pi) if self.target.hand != self.truth_target.hand else rotation_error_rad(self.truth_target.R_world, R)
        return pos, ori

    def ik_metrics(self) -> dict:
        ik = self.ik
        return {"ik_reachable": bool(ik.reachable) if ik else False, "ik_reason": ik.reason if ik else "not_planned",
                "ik_iterations": ik.iterations if ik else 0,
                "ik_ms_per_iter": round(ik.per_iter_ms, 4) if ik else None,
                "ik_pos_error_m": round(ik.pos_error_m, 5) if ik else None,
                "ik_com_margin_m": round(ik.com_margin_m, 4) if ik else None,
                "ik_torso_tilt_rad": round(ik.torso_tilt_rad, 4) if ik else None, "reach_refused": self.refused,
                "settled": self.settle_time is not None, "ik_corrections": self.corrections,
                "settle_time_s": None if self.settle_time is None else round(self.settle_time, 3)}
