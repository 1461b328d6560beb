"""One fish integrated on sim time: the state, its actuation, stepping, pacing and status.

No ROS import: fish_sim wraps it in a node (publishing, parameters, services), and the tests
drive it with a fake clock (test/test_engine.py).

* Sim time is an integer count of nanoseconds; the step is fixed (``fixed_step_ns``, one
  RKF45 step of ``FishModel.step``), so the run never depends on timer jitter.
* Before any trajectory the tail is at rest (theta1 = 0), unless ``wait_for_actuation``.
  Once one has been received the simulation never extrapolates: a step [t, t + h] is taken
  only when points beyond t + h are held; otherwise it waits, and resumes when they arrive.
* At each publish tick (every ``publish_period_ns`` of sim time) ``on_tick()`` is called;
  ``on_clock()`` when the sim time should be announced (a wait starts, and every
  WAIT_CLOCK_PERIOD while it lasts; a pause ends); ``on_status()`` when status() changes
  in a way a user should hear of (a failure, the end, a wait that outlasted
  WAIT_CLOCK_PERIOD and its end); ``on_failure(text)`` when the integration stops.
* ``hold(ticks_published)``: back-pressure. While it returns true, as fast as possible
  takes no step (a consumer in the same executor, such as a recorder, catches up).
* A non-finite state stops the integration; the last good state is kept; reset() recovers.
* The fin's reduced frequency is watched at every tick (fin_validity.ReducedFrequencyMonitor,
  ``fin_validity``): past fin.max_reduced_frequency, status() says WARN and names it, and
  ``on_fin_validity(text)`` is called once as it starts (text None as it ends).
"""

from __future__ import annotations

import math
import time
from typing import Callable, Iterable, Sequence

from ucika_ros.model.drivers import STEPS_BEYOND_POLYNOMIAL, STEPS_NON_FINITE
from ucika_ros.model.simulate import warm_up_stepping

from .actuation import (
    REST,
    ActuationGap,
    ActuationRejected,
    Sample,
    TrajectoryBuffer,
    at_rest,
    checked_points,
)
from .fin_validity import ReducedFrequencyMonitor
from .pacing import NS_PER_S, Pacer

__all__ = ["SimEngine"]


def _nothing(*args) -> None:
    pass


_warming: list = []


def start_warm_up() -> None:
    """Start loading the stepping code now (once per process): what the first SimEngine
    does, for a caller that knows an engine comes (nodes.graph, before rclpy starts)."""
    _compile_once()


def _compile_once() -> None:
    """Compile (or load from numba's disk cache) the stepping code once per process, when the
    first engine is made: a first compilation takes seconds, far beyond an update's budget.
    Only what an engine runs (model.warm_up_stepping), in a thread of its own on a model of
    its own (the engine's buffers are not shared): the node goes on setting up its
    publishers and discovering its peers meanwhile. numba loads and compiles under one lock
    (its global compiler lock), so a compiled call made before the warm-up ends waits for
    it (:func:`wait_compiled`) and then finds the code loaded."""
    if not _warming:
        import threading

        thread = threading.Thread(target=_warm_up, name="ucika_ros warm-up")
        _warming.append(thread)
        thread.start()


def _warm_up() -> None:
    try:
        warm_up_stepping()
    except Exception:  # noqa: BLE001 - the engine's own first compiled call raises it again
        pass


def wait_compiled() -> None:
    """Return once the process's warm-up (started by the first SimEngine) has ended."""
    if _warming and _warming[0].is_alive():
        _warming[0].join()


class SimEngine:
    """The simulated fish of one FishModel (see the module's docstring)."""

    #: As fast as possible: clock seconds of integration per update() (then the caller's
    #: other work runs; the driver's horizon of 0.5 s of sim time lasts far longer).
    AFAP_BUDGET = 0.004
    #: Clock seconds of integration one paced update() may take (then it returns and catches
    #: up later, or gives up catching up), whatever real_time_factor and the step.
    CALLBACK_BUDGET = 0.025
    #: While waiting for actuation, on_clock() is called this often [clock s]; a wait is
    #: reported (on_status) once it has lasted this long.
    WAIT_CLOCK_PERIOD = 0.2
    #: update()'s period while there is nothing to do, as fast as possible [clock s]: a
    #: fraction of WAIT_CLOCK_PERIOD, so the announced sim time keeps its pace.
    IDLE_PERIOD = 0.05
    #: update()'s period when paced [clock s].
    PACED_PERIOD = 0.005
    #: The most steps one compiled call takes (then the budget is checked again).
    MAX_STEPS_PER_CALL = 256
    #: Most points one trajectory may hold (motor_driver sends horizon / point_period + 3,
    #: at most 5003 with its ranges).
    MAX_ACTUATION_POINTS = 10_000

    def __init__(
        self,
        model,
        fixed_step_ns: int,
        publish_period_ns: int,
        *,
        real_time_factor: float = 1.0,
        end_ns: int = 0,
        wait_for_actuation: bool = False,
        paused: bool = False,
        initial_pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
        hold: Callable[[int], bool] | None = None,
        clock: Callable[[], float] = time.monotonic,
        on_tick: Callable[[], None] = _nothing,
        on_clock: Callable[[], None] = _nothing,
        on_status: Callable[[], None] = _nothing,
        on_failure: Callable[[str], None] = _nothing,
        on_fin_validity: Callable[[str | None], None] = _nothing,
    ):
        _compile_once()
        self.model = model
        self.dt_ns = max(1, int(fixed_step_ns))
        self.publish_period_ns = max(1, int(publish_period_ns))
        self.end_ns = int(end_ns)  # 0: never
        self.initial_pose = tuple(float(v) for v in initial_pose)
        self.hold = hold
        self.clock = clock
        self.pacer = Pacer(real_time_factor, clock)
        self.on_tick, self.on_clock, self.on_status, self.on_failure = (
            on_tick,
            on_clock,
            on_status,
            on_failure,
        )
        self.on_fin_validity = on_fin_validity
        self.fin_validity = ReducedFrequencyMonitor.from_parameters(model.params)
        self.tick_sample: Sample = at_rest(0.0)  # the actuation at the last publish tick
        self.buffer = TrajectoryBuffer()
        self.driver_seen = bool(wait_for_actuation)  # stepping on the buffer (else at rest)
        self.paused = bool(paused)
        self.failure: str | None = None
        self.waiting = False
        self.finished = False
        self.steps = 0
        self.wait_count = 0  # times the integration had to wait for actuation
        self.ticks_published = 0
        #: the sim time of the last publish tick [ns] (-1: none yet); a run whose end_ns is
        #: off the publish grid ends with a tick before end_ns
        self.last_tick_ns = -1
        self._wait_start = self._wait_clock = 0.0
        self._wait_reported = False
        self._restart()

    # ------------------------------------------------------------------ state and time
    def _restart(self) -> None:
        self.t_ns = 0
        self.state = self.model.initial_state(*self.initial_pose)
        self.next_pub_ns = 0
        self.pacer.release()

    @property
    def at_end(self) -> bool:
        """Whether the run has nothing more to step: finished, or the next step would pass
        end_ns (a fish following another's /clock is never asked past it, so it may not
        have said "finished")."""
        return self.finished or bool(self.end_ns and self.t_ns + self.dt_ns > self.end_ns)

    @property
    def sim_time(self) -> float:
        return self.t_ns * 1e-9

    @property
    def real_time_factor(self) -> float:
        return self.pacer.real_time_factor

    @real_time_factor.setter
    def real_time_factor(self, value: float) -> None:
        self.pacer.real_time_factor = value

    @property
    def achieved_rtf(self) -> float:
        return self.pacer.achieved

    def set_model(self, model, fixed_step_ns: int) -> None:
        """Go on from the current state with another model (changed parameters) and step.
        The state takes the new model's length (FishModel.fit_state: the fin's wake states
        start at 0 when the new model has them and the old one had not)."""
        self.model = model
        self.state = model.fit_state(self.state)
        self.dt_ns = max(1, int(fixed_step_ns))
        if self.fin_validity.configure(model.params):
            self._fin_validity_changed()

    def actuation(self) -> Callable[[float], Sample]:
        """theta1 (and its rate and acceleration) as a function of t [s]."""
        return self.buffer if self.driver_seen else at_rest

    def current_sample(self) -> Sample:
        """The actuation at the current sim time (at rest where none is held)."""
        try:
            return self.actuation()(self.sim_time)
        except ActuationGap:
            return at_rest(self.sim_time)

    def update_period(self) -> float:
        """How often update() should be called [clock s]: PACED_PERIOD when paced; as fast
        as possible 0 (at every chance), except while there is nothing to do (paused,
        stopped, finished, waiting for actuation): then IDLE_PERIOD."""
        if self.pacer.real_time_factor != 0.0:
            return self.PACED_PERIOD
        idle = (
            self.paused or self.failure is not None or self.finished or self.waiting and not self.can_step()
        )
        return self.IDLE_PERIOD if idle else 0.0

    # ------------------------------------------------------------------ actuation
    def add_actuation(self, stamp_ns: int, points: Iterable) -> str | None:
        """Take a trajectory (see actuation.checked_points for ``points``) into the buffer.

        Raises ActuationRejected for one that is malformed or unusable: stale (it ends
        before the sim time), rewriting actuation already used, or leaving a gap after the
        actuation held. Returns a warning for one taken that makes the tail jump (it starts
        before the sim time reached at rest), else None."""
        times, samples = checked_points(stamp_ns, points, self.model.linkage.max_theta1)
        if not times:
            return None
        if stamp_ns < 0 or times[-1] <= self.t_ns:
            # Stale (a replayed bag, a driver of an earlier run): nothing in it is usable, and
            # taking it would leave the simulation waiting at its end for ever.
            raise ActuationRejected(
                "stale",
                "ignoring tail_actuation %s: it ends at %.6f s, not after the sim time %.6f s"
                % (
                    "with a negative stamp" if stamp_ns < 0 else "from the past",
                    times[-1] * 1e-9,
                    self.sim_time,
                ),
            )
        held_end = self.buffer.end_ns
        first = not self.driver_seen
        if held_end is not None and times[0] < self.t_ns:
            # It would rewrite actuation already integrated (never sent by motor_driver, which
            # only appends after what it sent; another graph on the same domain?): refuse it.
            raise ActuationRejected(
                "past",
                "ignoring tail_actuation starting at %.6f s, before the sim time "
                "%.6f s: it would change actuation already used" % (times[0] * 1e-9, self.sim_time),
            )
        if (held_end is None and times[0] > self.t_ns and not first) or (
            held_end is not None and times[0] > held_end
        ):
            # Would leave a gap (a message sent before a reset): ignore it.
            raise ActuationRejected(
                "gap",
                "ignoring tail_actuation starting at %.6f s: it would leave a gap "
                "after the actuation held (to %s; sim time %.6f s)"
                % (
                    times[0] * 1e-9,
                    "nothing" if held_end is None else "%.6f s" % (held_end * 1e-9),
                    self.sim_time,
                ),
            )
        warning = None
        if first and times[0] < self.t_ns:
            warning = (
                "tail_actuation starts at %.6f s, before the sim time %.6f s reached with the tail "
                "at rest; the tail jumps to it" % (times[0] * 1e-9, self.sim_time)
            )
        self.buffer.replace(times, samples)
        if first and times[0] > self.t_ns:
            self.buffer.rest_before_start = True  # at rest until the first point
        self.driver_seen = True
        return warning

    def can_step(self, dt_ns: int | None = None) -> bool:
        """Whether the actuation for the next step is held."""
        if not self.driver_seen:
            return True
        dt_ns = self.dt_ns if dt_ns is None else dt_ns
        return self.buffer.covers(self.t_ns) and self.t_ns + dt_ns < self.buffer.end_ns

    # ------------------------------------------------------------------ stepping
    def advance(self, max_steps: int, until_ns: int | None = None, budget: float | None = None) -> int:
        """Take up to ``max_steps`` steps (not past ``until_ns``, not beyond ``budget`` clock
        seconds, checked at publish ticks and every MAX_STEPS_PER_CALL steps), calling
        on_tick() at ticks. The steps between two events (a tick, the end of the actuation
        held, ``until_ns``, ``end_ns``) are one compiled call (FishModel.steps_on_trajectory).
        Returns the steps taken."""
        wait_compiled()  # the budget counts from when the compiled code is there
        done = 0
        deadline = None if budget is None else self.clock() + budget
        while done < max_steps and self.failure is None and not self.paused:
            dt_ns = self.dt_ns
            if until_ns is not None and self.t_ns + dt_ns > until_ns:
                break
            if self.end_ns and self.t_ns + dt_ns > self.end_ns:
                if not self.finished:
                    self.finished = True
                    self.on_status()  # "finished", with the run's last figures
                break
            if not self.can_step(dt_ns):
                self._set_waiting(True)
                break
            self._set_waiting(False)
            if self.t_ns >= self.next_pub_ns:
                self.publish_tick()  # the tick at t = 0 (or after a reset), as the run starts
            # Steps to the next event: each bound is >= 1 (checked above).
            n = min(
                max_steps - done, self.MAX_STEPS_PER_CALL, max(1, -(-(self.next_pub_ns - self.t_ns) // dt_ns))
            )
            if until_ns is not None:
                n = min(n, (until_ns - self.t_ns) // dt_ns)
            if self.end_ns:
                n = min(n, (self.end_ns - self.t_ns) // dt_ns)
            if self.driver_seen:  # every step [t, t + dt] needs points beyond t + dt
                n = min(n, (self.buffer.end_ns - self.t_ns - 1) // dt_ns)
            taken = self._take_steps(n, dt_ns)
            done += taken
            if taken:
                self.finished = False  # end_ns was raised
            if self.failure is not None or taken == 0:
                break
            if self.t_ns >= self.next_pub_ns:
                self.publish_tick()
                if self.driver_seen:
                    self.buffer.prune(self.t_ns)
                if deadline is not None and self.clock() >= deadline:
                    break  # let the caller's other work run (the driver's /clock)
                if self.hold is not None and self.hold(self.ticks_published):
                    break  # a consumer is behind: let it catch up
            elif deadline is not None and self.clock() >= deadline:
                break  # many steps between ticks: the budget holds all the same
        return done

    def _take_steps(self, n: int, dt_ns: int) -> int:
        """n steps (fewer if the state turns non-finite); returns the steps taken."""
        held = self.buffer if self.driver_seen else REST
        times, points = held.arrays()
        try:
            new, taken, status = self.model.steps_on_trajectory(
                self.state, self.t_ns, dt_ns, n, times, points, held.rest_before_start
            )
        except (ArithmeticError, ValueError) as err:
            return self._fail(self.t_ns * 1e-9, str(err))
        if taken:
            self.state = new
            self.t_ns += taken * dt_ns
            self.steps += taken
        if status == STEPS_BEYOND_POLYNOMIAL:
            # theta1 outside the tail polynomial's range: this step on the exact linkage
            t = self.t_ns * 1e-9
            try:
                one = self.model.step(self.state, t, dt_ns * 1e-9, self.actuation())
                ok = len(one) == len(self.state) and math.isfinite(sum(one))  # 8 or 10 (wake states)
            except (ArithmeticError, ValueError) as err:
                ok, one = False, str(err)
            if not ok:
                return taken + self._fail(t, one if isinstance(one, str) else None)
            self.state = one
            self.t_ns += dt_ns
            self.steps += 1
            taken += 1
        elif status == STEPS_NON_FINITE:
            return taken + self._fail(self.t_ns * 1e-9, None)
        return taken

    def _fail(self, t: float, why: str | None) -> int:
        self.failure = (
            f"integration stopped at t = {t:.6f} s: non-finite state"
            + (f" ({why})" if why else "")
            + "; call ~/reset"
        )
        self.on_failure(self.failure)
        self.on_status()
        return 0

    def publish_tick(self) -> None:
        """A publish tick at the current sim time: ``tick_sample`` set (the actuation now,
        for on_tick), the fin's reduced frequency watched, on_tick(), then the next tick is due."""
        wait_compiled()
        self.tick_sample = sample = self.current_sample()
        if self.driver_seen:  # (at rest the tail does not beat)
            if self.fin_validity.add(self.sim_time, sample[1], self.state[0], self.state[1]):
                self._fin_validity_changed()
        self.on_tick()
        self.ticks_published += 1
        self.last_tick_ns = self.t_ns
        while self.next_pub_ns <= self.t_ns:
            self.next_pub_ns += self.publish_period_ns

    def _fin_validity_changed(self) -> None:
        self.on_fin_validity(self.fin_validity.message())
        self.on_status()  # a change of level

    # ------------------------------------------------------------------ pacing
    def update(self) -> None:
        """Step as the pacing asks now: as fast as possible for AFAP_BUDGET (unless held),
        or to the sim time due by the clock (within CALLBACK_BUDGET)."""
        if self.paused or self.failure is not None:
            self.pacer.release()
            return
        self._report_wait()
        if self.waiting:
            # Keep telling where we wait: a driver started (or restarted) meanwhile needs it.
            now = self.clock()
            if now - self._wait_clock >= self.WAIT_CLOCK_PERIOD:
                self._wait_clock = now
                self.on_clock()
        rtf = self.pacer.real_time_factor
        if rtf == 0.0:
            if self.hold is None or not self.hold(self.ticks_published):
                self.advance(max_steps=1_000_000, budget=self.AFAP_BUDGET)
        else:
            was_waiting = self.waiting
            if was_waiting and self.can_step():
                self._set_waiting(False)  # the actuation came: pace on from here
            target = self.pacer.target(self.t_ns, restart=was_waiting)
            self.advance(
                max_steps=max(1, round(0.05 * rtf * NS_PER_S / self.dt_ns)) + 1,
                until_ns=target,
                budget=self.CALLBACK_BUDGET,
            )
            self.pacer.settle(target, self.t_ns)
        self.pacer.measure(self.t_ns)

    def follow(self, target_ns: int) -> None:
        """Step towards another simulation's clock (a fish among several on one /clock): up
        to ``target_ns`` at most, within CALLBACK_BUDGET, unless held. No pacing of its own:
        the clock's source paces the world."""
        if self.paused or self.failure is not None:
            return
        self._report_wait()
        if self.hold is None or not self.hold(self.ticks_published):
            self.advance(max_steps=1_000_000, until_ns=int(target_ns), budget=self.CALLBACK_BUDGET)
        self.pacer.measure(self.t_ns)

    # ------------------------------------------------------------------ waiting, status
    def _set_waiting(self, waiting: bool) -> None:
        """Waiting for actuation starts or ends. on_status() hears only of a wait that
        outlasts WAIT_CLOCK_PERIOD (_report_wait): as fast as possible, the simulation waits
        a few ms for each horizon of the driver, the normal flow, and a report per horizon
        would flood /diagnostics. ``wait_count`` counts all."""
        if waiting != self.waiting:
            self.waiting = waiting
            if waiting:
                self.wait_count += 1
                self._wait_clock = self._wait_start = self.clock()
                self._wait_reported = False
                self.on_clock()  # tell the driver where we are, so it extends the horizon
            elif self._wait_reported:
                self.on_status()  # back from a reported wait

    def _report_wait(self) -> None:
        if (
            self.waiting
            and not self._wait_reported
            and self.clock() - self._wait_start >= self.WAIT_CLOCK_PERIOD
        ):
            self._wait_reported = True
            self.on_status()

    def status(self) -> tuple[str, str]:
        """(level "OK" | "WARN" | "ERROR", what the simulation is doing)."""
        if self.failure is not None:
            return "ERROR", self.failure
        level = "OK"
        if self.waiting and self._wait_reported:
            level, text = "WARN", "waiting for tail_actuation"
        elif self.waiting:  # a wait shorter than WAIT_CLOCK_PERIOD: a driver's next horizon
            text = "running, at the end of the actuation held"
        elif self.paused:
            text = "paused"
        elif self.finished:
            text = "finished: end_time reached"
        else:
            text = "running" if self.driver_seen else "running, tail at rest (no tail_actuation yet)"
        fin = self.fin_validity.message()
        return ("WARN", f"{text}; {fin}") if fin else (level, text)

    def status_values(self) -> dict:
        """The figures of the run, by name (the /diagnostics values)."""
        return {
            "sim_time": self.sim_time,
            "steps": self.steps,
            "real_time_factor_target": self.pacer.real_time_factor,
            "real_time_factor_achieved": self.pacer.achieved,
            "fixed_step": self.dt_ns * 1e-9,
            "paused": self.paused,
            "waiting_for_actuation": self.waiting,
            "actuation_waits": self.wait_count,
            "actuation": "tail_actuation" if self.driver_seen else "at rest",
            "actuation_held_until": (self.buffer.end_ns * 1e-9 if self.buffer.end_ns is not None else "none"),
            **self.fin_validity.values(),
        }

    # ------------------------------------------------------------------ reset, pause
    def reset(self, initial_pose: Sequence[float] | None = None) -> None:
        """Back to rest at t = 0 (at ``initial_pose`` if given), failure and end cleared, a
        tick at once. The actuation held is dropped unless the run was still at t = 0 (the
        driver restarts its trajectory when the sim time jumps back)."""
        was_zero = self.t_ns == 0
        if initial_pose is not None:
            self.initial_pose = tuple(float(v) for v in initial_pose)
        self._restart()
        self.failure = None
        self.waiting = False
        self.finished = False
        if not was_zero:
            self.buffer.clear()
        if self.fin_validity.clear():
            self.on_fin_validity(None)  # (reset's caller publishes the status)
        self.publish_tick()

    def pause(self, paused: bool) -> None:
        """Pause or resume; a resume announces the sim time (on_clock)."""
        self.paused = bool(paused)
        self.pacer.release()
        if not self.paused:
            self.on_clock()
