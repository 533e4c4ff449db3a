"""SUMO adapter: the only module that imports libsumo.

libsumo runs one simulation per process (a second ``start`` silently replaces the first). The
first :class:`SumoSimulation` of a process therefore drives libsumo in-process; any further one
that is alive at the same time runs its libsumo in a child process behind the same small verbs
(``reset``, ``step``, ``close``), one round trip per step. Parallel rollouts use worker processes,
each with an in-process SUMO.

Every verb returns a :class:`SumoState`: plain data, so it crosses a pipe unchanged.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import sys
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path

from hero_sumo.sim.scenario import Scenario, ScenarioError


class SumoError(RuntimeError):
    """SUMO failed while running (not a user input problem: those are ScenarioError)."""


@dataclass
class VehicleInfo:
    """Static facts of a SUMO-driven vehicle, sent once when it departs."""

    length: float
    width: float
    height: float
    color: tuple[float, float, float]
    type_id: str


@dataclass
class SumoState:
    """SUMO at one instant. Positions are front bumpers in network coordinates, angles in degrees."""

    time: float
    traffic: dict[str, tuple[float, float, float, float, str]]  # id -> (x, y, angle, speed, lane_id)
    learners: dict[str, tuple[float, float, float, str]]  # id -> (x, y, angle, lane_id)
    departed: dict[str, VehicleInfo] = field(default_factory=dict)  # SUMO-driven vehicles that appeared
    arrived: list[str] = field(default_factory=list)  # SUMO-driven vehicles that left
    collisions: list[tuple[str, str, str]] = field(default_factory=list)  # (collider, victim, type)


_owner_lock = threading.Lock()
_owner: object | None = None  # the SumoSimulation that holds this process's libsumo


class _LocalSumo:
    """libsumo in this process."""

    def __init__(self, scenario: Scenario, warnings: bool = False):
        import libsumo

        self._ls = libsumo
        self.scenario = scenario
        self.warnings = warnings
        self.learner_ids = scenario.learner_ids
        self._learner_set = set(self.learner_ids)
        self._running = False
        self._state_file: str | None = None
        self._tmpdir = tempfile.TemporaryDirectory(prefix="hero_sumo_")
        self._traffic_ids: list[str] = []

    # -- lifecycle -----------------------------------------------------------------------
    def reset(self, seed: int | None) -> SumoState:
        """Back to the scenario's start. A seed reloads SUMO with ``--seed``; None restores the
        saved initial state (``loadState``, several times faster; SUMO's RNG then continues)."""
        ls = self._ls
        said = ""
        try:
            if seed is not None or self._state_file is None:
                args = self.scenario.sumo_args(seed if seed is not None else 0, self.warnings)
                with self._sumo_messages() as said_file:
                    try:
                        if self._running:
                            ls.load(args)
                        else:
                            ls.start(["sumo", *args])
                            self._running = True
                    finally:
                        said = said_file.read_text(errors="replace").strip()
                if said:  # what SUMO printed while loading (its warnings), printed as it would have been
                    print(said, file=sys.stderr)
                ls.simulationStep()  # inserts the vehicles departing at the begin time
                self._state_file = os.path.join(self._tmpdir.name, "initial.xml")
                ls.simulation.saveState(self._state_file)
            else:
                ls.simulation.loadState(self._state_file)
        except ls.TraCIException as exc:
            self._running = self._running and self._alive()
            errors = [line.removeprefix("Error: ").strip() for line in said.splitlines() if line.startswith("Error")]
            why = "; ".join(errors) or str(exc)
            raise ScenarioError(self.scenario.path, f"SUMO refused the scenario: {why} (run `sumo -c {self.scenario.path}` for details)") from None
        present = set(ls.vehicle.getIDList())
        missing = [v for v in self.learner_ids if v not in present]
        if missing:
            spec = next(s for s in self.scenario.learners if s.id == missing[0])
            raise ScenarioError(
                spec.source,
                f"learner(s) {', '.join(missing)} could not be inserted at the begin time; "
                "give each learner a free departPos/departLane (no overlap with other vehicles)",
            )
        for vid in self.learner_ids:
            ls.vehicle.setSpeedMode(vid, 0)
            ls.vehicle.setLaneChangeMode(vid, 0)
        self._traffic_ids = []
        departed = {v: self._info(v) for v in ls.vehicle.getIDList() if v not in self._learner_set}
        return self._state(departed, [])

    def step(self, moves: dict[str, tuple[float, float, float, float]]) -> SumoState:
        """Place each learner (front x, y, angle deg, speed) exactly, then advance SUMO one step."""
        ls = self._ls
        try:
            for vid, (fx, fy, angle, speed) in moves.items():
                ls.vehicle.moveToXY(vid, "", -1, fx, fy, angle, keepRoute=2)
                ls.vehicle.setPreviousSpeed(vid, max(float(speed), 0.0))
            ls.simulationStep()
            departed = {v: self._info(v) for v in ls.simulation.getDepartedIDList() if v not in self._learner_set}
            arrived = [v for v in ls.simulation.getArrivedIDList() if v not in self._learner_set]
        except ls.TraCIException as exc:
            raise SumoError(f"SUMO step failed at t={self._time():.2f}s: {exc}") from None
        return self._state(departed, arrived)

    def close(self) -> None:
        if self._running:
            try:
                self._ls.close()
            except Exception:  # noqa: BLE001 - closing a dead simulation is not an error
                pass
            self._running = False
        self._tmpdir.cleanup()

    # -- helpers -------------------------------------------------------------------------
    @contextlib.contextmanager
    def _sumo_messages(self):
        """SUMO prints its load errors to the process's stderr, beside the exception that only says
        "Process Error": while it loads, stderr goes to a file, so the error can say what SUMO said."""
        path = Path(self._tmpdir.name) / "sumo_messages.txt"
        sys.stderr.flush()
        saved = os.dup(2)
        try:
            with open(path, "wb") as fh:
                os.dup2(fh.fileno(), 2)
                yield path
        finally:
            os.dup2(saved, 2)
            os.close(saved)

    def _alive(self) -> bool:
        try:
            self._ls.simulation.getTime()
            return True
        except Exception:  # noqa: BLE001
            return False

    def _time(self) -> float:
        try:
            return self._ls.simulation.getTime()
        except Exception:  # noqa: BLE001
            return float("nan")

    def _info(self, vid: str) -> VehicleInfo:
        v = self._ls.vehicle
        type_id = v.getTypeID(vid)
        r, g, b, _ = v.getColor(vid)
        if (r, g, b) == (255, 255, 0):  # SUMO's default vehicle colour: take the vType's if it has one
            r, g, b, _ = self._ls.vehicletype.getColor(type_id)
        return VehicleInfo(v.getLength(vid), v.getWidth(vid), v.getHeight(vid), (r / 255, g / 255, b / 255), type_id)

    def _state(self, departed: dict[str, VehicleInfo], arrived: list[str]) -> SumoState:
        v = self._ls.vehicle
        if departed or arrived:
            gone = set(arrived)
            self._traffic_ids = [t for t in self._traffic_ids if t not in gone] + [d for d in departed if d not in gone]
        traffic = {}
        for vid in self._traffic_ids:
            x, y = v.getPosition(vid)
            traffic[vid] = (x, y, v.getAngle(vid), v.getSpeed(vid), v.getLaneID(vid))
        learners = {}
        for vid in self.learner_ids:
            x, y = v.getPosition(vid)
            learners[vid] = (x, y, v.getAngle(vid), v.getLaneID(vid))
        collisions = [(c.collider, c.victim, c.type) for c in self._ls.simulation.getCollisions()]
        return SumoState(self._ls.simulation.getTime(), traffic, learners, departed, arrived, collisions)


def _serve(conn, scenario: Scenario, warnings: bool) -> None:
    """Child-process loop for a SumoSimulation that could not have this process's libsumo."""
    sim = _LocalSumo(scenario, warnings)
    try:
        while True:
            verb, arg = conn.recv()
            if verb == "close":
                break
            try:
                conn.send(("ok", getattr(sim, verb)(arg)))
            except (ScenarioError, SumoError) as exc:
                conn.send(("error", exc))
            except Exception as exc:  # noqa: BLE001 - libsumo's own errors become the project's, with their message
                conn.send(("error", SumoError(f"SUMO failed in '{verb}': {type(exc).__name__}: {exc}")))
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        sim.close()
        conn.close()
    exit_now()


def exit_now() -> None:
    """A child process's clean end once what it holds is closed (this SUMO server, a rollout or
    validation worker): exit without the interpreter's teardown of torch, Bullet and SUMO's modules
    (half a second or more, for which the parent would wait)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


class _RemoteSumo:
    """The same verbs as _LocalSumo, served by a child process."""

    def __init__(self, scenario: Scenario, warnings: bool = False, timeout: float = 60.0):
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, scenario, warnings), daemon=True)
        self._proc.start()
        child.close()
        self._timeout = timeout
        self._gone: str | None = None  # why the child is no longer usable

    def _call(self, verb, arg):
        if self._gone:
            raise SumoError(f"{self._gone}; make a new environment (close this one)")
        try:
            self._conn.send((verb, arg))
            if not self._conn.poll(self._timeout):
                self._stop(f"the SUMO child process did not answer '{verb}' within {self._timeout:g} s and was stopped")
                raise SumoError(self._gone)
            status, payload = self._conn.recv()
        except (EOFError, BrokenPipeError, ConnectionResetError, OSError):
            self._proc.join(timeout=5)
            self._stop(f"the SUMO child process died (exit code {self._proc.exitcode})")
            raise SumoError(self._gone) from None
        if status == "error":
            raise payload
        return payload

    def _stop(self, why: str) -> None:
        """Kill the child and drain nothing more from it: a late reply can never be read as the next one's."""
        self._gone = why
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(timeout=5)
        self._conn.close()

    def reset(self, seed):
        return self._call("reset", seed)

    def step(self, moves):
        return self._call("step", moves)

    def close(self):
        if self._gone:
            return
        try:
            self._conn.send(("close", None))
        except (BrokenPipeError, OSError):
            pass
        self._proc.join(timeout=5)
        self._stop("closed")


class SumoSimulation:
    """SUMO for one environment. ``backend``: "auto" (in-process unless another simulation in this
    process already holds libsumo), "local" or "process"."""

    def __init__(self, scenario: Scenario, backend: str = "auto", warnings: bool = False):
        global _owner
        if backend not in ("auto", "local", "process"):
            raise ValueError(f"backend must be 'auto', 'local' or 'process', got {backend!r}")
        self.scenario = scenario
        self.step_length = scenario.step_length
        self._impl = None
        with _owner_lock:
            local = backend == "local" or (backend == "auto" and _owner is None)
            if local and _owner is not None:
                raise RuntimeError("libsumo already runs a simulation in this process; use backend='process' or 'auto'")
            if local:
                _owner = self
        self.in_process = local
        self._impl = _LocalSumo(scenario, warnings) if local else _RemoteSumo(scenario, warnings)

    def reset(self, seed: int | None = None) -> SumoState:
        return self._impl.reset(seed)

    def step(self, moves: dict[str, tuple[float, float, float, float]]) -> SumoState:
        return self._impl.step(moves)

    def close(self) -> None:
        global _owner
        if self._impl is not None:
            self._impl.close()
            self._impl = None
        with _owner_lock:
            if _owner is self:
                _owner = None

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass
