"""Disturbing a simulator in flight through its own parameters, and putting them back (the I/O).

One code path for the bundled mock and a real SITL: everything goes over MAVLink — PARAM_REQUEST_READ
before the flight, PARAM_SET confirmed by its PARAM_VALUE echo at the scenario's moment, PARAM_SET of the
originals when the disturbed segment ends or the flight ends, however it ends. What to set comes from
:mod:`offboard.hil.disturbance` (sans-IO).

* :func:`prepare` — before flying, on a short-lived connection to the target: the autopilot (its
  HEARTBEAT), the parameters a previous run left changed (the journal, below: put back first, said
  so), the parameters the disturbance needs (PARAM_REQUEST_READ); a target without them is not
  disturbed — the flight is *not applicable*, with the reason (:class:`NotApplicable`).
* :class:`Injector` — beside the daemon's flight, on the daemon's own link (a UDP port or ArduPilot's
  TCP serial takes one client): waits for "segment N reached" in the mission log, sleeps
  ``after_reached_s`` on the vehicle's clock, sets each parameter and waits for its echo, then, at
  "segment N done", sets the originals back. Each set and restore is a daemon event of kind ``inject``
  at the vehicle's time (so in the flight's MCAP); "inject: disturbance started" marks the injection
  time (the last parameter's confirmation), from which the metrics count.
* :func:`restore_after` — after the flight (ended, failed, interrupted, the daemon gone): whatever the
  journal still holds is put back on a fresh connection.

**The journal** (:class:`Journal`): a JSON file per target, written *before* each PARAM_SET with the
original value, an entry removed once its restore was confirmed. A run that finds one for its target
says so and puts those parameters back before flying — when the target still holds the value the run
set (a value changed since by someone else is left alone, and the flight is not flown); a crashed run,
a killed worker, a power cut cannot leave a SITL disturbed for the next flight unnoticed. Default
location: ``$OFFBOARD_INJECT_JOURNAL_DIR``, else ``$XDG_CACHE_HOME/offboard/inject`` (``~/.cache``),
one ``<target>.json`` per target URL; a mock flight keeps its own in the flight's folder (the mock
lives only as long as its flight). ``offboard hil restore --target URL`` does the restore alone.

Coupling to :class:`~offboard.daemon.daemon.OffboardDaemon` (kept to these attributes): ``link``
(``param_set``), ``link_open``, ``runner.log`` (the mission's "segment N reached / done"),
``vehicle_clock`` (sleep on the vehicle's time), ``vehicle_time_s``, ``event(text, kind)``.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import struct
import time
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from offboard.daemon.link import CommandTimeout, NoVehicle, VehicleLink
from offboard.hil.disturbance import (
    At,
    Disturbance,
    InjectionPlan,
    InjectSpec,
    NotMappable,
    ParamChange,
    missing_reason,
    needed,
    plan,
    preexisting,
)
from offboard.mavlink.connection import MavConnection

#: How long one parameter read may take before the target is taken not to have it (per try, tries).
PROBE_TIMEOUT_S = 0.5
PROBE_RETRIES = 2
#: One PARAM_SET's wait for its echo, and the tries (the daemon's link counts these on its clock).
SET_TIMEOUT_S = 1.0
SET_RETRIES = 3
_SEG = re.compile(r"segment (\d+) (?:\((\w+)\) )?(started|reached|done)")
#: The event text that marks the injection time (the last change confirmed).
STARTED = "inject: disturbance started"


class InjectError(RuntimeError):
    """A parameter could not be read, set or put back as needed (the message says which and why)."""


class NotApplicable(Exception):
    """The target cannot be disturbed this way; ``args[0]`` is the reason, :attr:`autopilot` who answered."""

    def __init__(self, reason: str, autopilot: str | None) -> None:
        super().__init__(reason)
        self.autopilot = autopilot


def f32(x: float) -> float:
    """*x* rounded to float32 (what a parameter carries)."""
    return float(struct.unpack("<f", struct.pack("<f", x))[0]) if math.isfinite(x) else x


# ------------------------------------------------------------------------------------------ journal
def default_journal_dir() -> Path:
    env = os.environ.get("OFFBOARD_INJECT_JOURNAL_DIR")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "offboard" / "inject"


def journal_path_for(target: str, directory: Path | None = None) -> Path:
    """The journal of target URL *target*: ``<dir>/<target as a file name>.json``."""
    name = re.sub(r"[^A-Za-z0-9_.-]+", "-", target).strip("-") or "target"
    return (directory or default_journal_dir()) / f"{name}.json"


class Journal:
    """The parameters changed on one target and not yet put back (module docstring), in the order set."""

    def __init__(self, path: Path, target: str) -> None:
        self.path, self.target = path, target

    def entries(self) -> list[dict[str, Any]]:
        """The pending entries: name, original, value, param_type, target, system, autopilot, written."""
        if not self.path.exists():
            return []
        try:
            data = json.loads(self.path.read_text())
        except (OSError, ValueError) as exc:
            raise InjectError(f"{self.path}: the injection journal does not read ({exc}); check the target's "
                              "parameters by hand and delete the file") from None
        return list(data.get("pending", [])) if isinstance(data, dict) else []

    def _write(self, pending: list[dict[str, Any]]) -> None:
        if not pending:
            with contextlib.suppress(FileNotFoundError):
                self.path.unlink()
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(".tmp")
        with open(tmp, "w") as f:
            json.dump({"target": self.target, "pending": pending}, f, indent=2)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)  # atomic: a crash leaves the old journal or the new one, never half

    def before_set(self, ch: ParamChange, system: int | None, autopilot: str) -> None:
        """Note *ch* before it is sent (an entry already pending for the name keeps its first original)."""
        pending = self.entries()
        old = next((e for e in pending if e["name"] == ch.name), None)
        if old is not None:
            old["value"] = ch.value
        else:
            pending.append({"name": ch.name, "original": ch.original, "value": ch.value, "param_type": ch.param_type,
                            "target": self.target, "system": system, "autopilot": autopilot,
                            "written": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
        self._write(pending)

    def restored(self, name: str) -> None:
        self._write([e for e in self.entries() if e["name"] != name])


# ------------------------------------------------------------------------------------------ links
@contextlib.asynccontextmanager
async def vehicle_link(url: str, timeout_s: float) -> AsyncIterator[tuple[VehicleLink, Any]]:
    """A short-lived connection to the autopilot at *url* (not the daemon's): (link, its HEARTBEAT).
    :class:`NoVehicle` when none answers within *timeout_s*."""
    async with MavConnection(url, system_id=255, component_id=190) as conn:
        link = VehicleLink(conn)
        if conn.endpoint.scheme in ("udpout", "tcp", "serial"):
            link.send_heartbeat()  # a listening vehicle must hear us first
        hb = await link.wait_for_vehicle(timeout_s)
        yield link, hb


def autopilot_of(hb: Any) -> str | None:
    from offboard.daemon.autopilot import kind_from_heartbeat

    return kind_from_heartbeat(int(hb.autopilot))


async def read_params(link: VehicleLink, names: tuple[str, ...] | list[str]) -> tuple[dict[str, tuple[float, int]],
                                                                                  list[str]]:
    """({name: (value, MAV_PARAM_TYPE)}, [the first name the target did not answer for]) — PARAM_REQUEST_READ
    each, in order, up to the first one missing (a target without one is not disturbed anyway: each further
    read would only wait out its timeout)."""
    values: dict[str, tuple[float, int]] = {}
    for name in names:
        try:
            values[name] = await link.param_read(name, PROBE_TIMEOUT_S, PROBE_RETRIES)
        except CommandTimeout:
            return values, [name]
    return values, []


def _same(a: float, b: float) -> bool:
    return f32(a) == f32(b)


async def set_confirmed(link: VehicleLink, name: str, value: float, param_type: int) -> float:
    """PARAM_SET *name* and wait for its echo; the value read back. :class:`InjectError` if no echo."""
    try:
        return await link.param_set(name, value, param_type, SET_TIMEOUT_S, SET_RETRIES)
    except CommandTimeout as exc:
        raise InjectError(f"PARAM_SET {name} {value:g}: {exc}") from None


async def put_back(link: VehicleLink, journal: Journal, note: Callable[[str], None]) -> list[str]:
    """Put every parameter *journal* holds back to its original, newest first, each confirmed by its echo
    and then struck from the journal. A parameter that no longer holds the value the run set was changed
    by someone else since: it is left alone and struck too (said so in *note*). Returns the names that
    could not be put back (still in the journal)."""
    failed = []
    for e in reversed(journal.entries()):
        name, original, ptype = e["name"], float(e["original"]), int(e["param_type"])
        try:
            current, _ = await link.param_read(name, PROBE_TIMEOUT_S, PROBE_RETRIES)
        except CommandTimeout:
            failed.append(name)
            note(f"inject: {name} did not answer a read: NOT restored (still in {journal.path})")
            continue
        if _same(current, original):
            journal.restored(name)
            note(f"inject: {name} already back at {original:g}")
            continue
        if not _same(current, float(e["value"])):
            journal.restored(name)
            note(f"inject: {name} is {current:g}, neither what this tool set ({float(e['value']):g}) nor the "
                 f"original ({original:g}): changed by someone else since; left alone")
            continue
        try:
            got = await set_confirmed(link, name, original, ptype)
        except InjectError as exc:
            failed.append(name)
            note(f"inject: {exc}: NOT restored (still in {journal.path})")
            continue
        if _same(got, original):
            journal.restored(name)
            note(f"inject: restored {name} to {original:g} (confirmed)")
        else:
            failed.append(name)
            note(f"inject: restoring {name}: the target reads back {got:g}, not {original:g}: NOT restored")
    return failed


# ------------------------------------------------------------------------------------------ before
@dataclass
class Prepared:
    """What :func:`prepare` found: the plan, who answered, and what it said about the target."""

    plan: InjectionPlan
    autopilot: str
    system: int
    #: Parameters that already disturbed before the flight (not at their neutral value).
    preexisting: list[str] = field(default_factory=list)
    #: What happened before the flight: leftovers put back, notes of the mapping.
    notes: list[str] = field(default_factory=list)


async def prepare(url: str, spec: InjectSpec, journal: Journal, timeout_s: float,
                  note: Callable[[str], None] | None = None,
                  replay: list[tuple[str, float]] | None = None) -> Prepared:
    """Connect to *url* on a short-lived link, put back what *journal* holds, read the parameters *spec*'s
    disturbance needs and plan it — or, with *replay*, plan exactly those (name, value) sets (another
    flight's, as recorded: ``offboard fidelity``). :class:`NotApplicable` when the autopilot cannot make it
    or the target lacks the parameters; :class:`InjectError` when a leftover could not be put back;
    :class:`NoVehicle` when nobody answers."""
    notes: list[str] = []

    def say(text: str) -> None:
        notes.append(text)
        if note is not None:
            note(text)

    async with vehicle_link(url, timeout_s) as (link, hb):
        autopilot = autopilot_of(hb)
        if autopilot is None:
            raise NotApplicable(f"autopilot type {hb.autopilot} in the HEARTBEAT: no simulation parameters known",
                                None)
        pending = journal.entries()
        if pending:
            names = ", ".join(f"{e['name']}={e['value']:g} (was {e['original']:g})" for e in pending)
            say(f"inject: a previous run left {names} on {journal.target} ({journal.path}); putting it back "
                "before flying")
            failed = await put_back(link, journal, say)
            if failed:
                raise InjectError(f"a previous run's change of {', '.join(failed)} on {journal.target} could not be "
                                  f"put back (journal {journal.path}): not flying a disturbed vehicle")
        try:
            names = needed(spec.disturbance, autopilot) if replay is None else tuple(n for n, _ in replay)
        except NotMappable as exc:
            raise NotApplicable(str(exc), autopilot) from None
        values, missing = await read_params(link, names)
        try:
            if replay is None:
                p = plan(spec.disturbance, autopilot, values)  # NotMappable naming the missing parameter
            elif missing:
                raise NotMappable(missing_reason(missing, autopilot))
            else:
                p = InjectionPlan(autopilot, f"{spec.disturbance.kind}, replayed: "
                                  + ", ".join(f"{n} {v:g}" for n, v in replay),
                                  tuple(ParamChange(n, f32(v), values[n][0], values[n][1]) for n, v in replay))
        except NotMappable as exc:
            raise NotApplicable(str(exc), autopilot) from None
        pre = preexisting(values)
        for text in pre:
            say(f"inject: before the flight {text}: a disturbance left by another run or tool?")
        return Prepared(p, autopilot, int(hb.get_srcSystem()), pre, notes)


# ------------------------------------------------------------------------------------------ in flight
@dataclass
class InjectRecord:
    """What happened to the injection in one flight (typed; the events carry the same as text)."""

    description: str
    plan: list[dict[str, Any]]
    notes: list[str]
    preexisting: list[str]
    #: Vehicle time of the injection (the last change confirmed), s; None: it did not happen.
    t_inject_s: float | None = None
    #: Every change was confirmed by its echo with the value wanted.
    confirmed: bool = False
    #: Nothing this run changed is left changed: every change back at its original, confirmed (in flight or
    #: after it), or none made.
    restored: bool = False
    #: Where the restore happened: "in flight" (segment done), "after the flight", or None.
    restored_how: str | None = None
    t_restore_s: float | None = None
    log: list[str] = field(default_factory=list)


def segment_event_time(log: list[tuple[float, str]], index: int, what: str) -> float | None:
    """The time of the mission runner's first "segment *index* … *what*" line in *log* (None: not yet)."""
    for t, text in log:
        m = _SEG.match(text)
        if m and int(m.group(1)) == index and m.group(3) == what:
            return t
    return None


class Injector:
    """The injection beside one flight (module docstring). :meth:`run` is a task next to the daemon's."""

    def __init__(self, spec: InjectSpec, prepared: Prepared, journal: Journal) -> None:
        self.spec, self.prepared, self.journal = spec, prepared, journal
        p = prepared.plan
        self.record = InjectRecord(
            description=p.description, notes=[*p.notes, *prepared.notes], preexisting=list(prepared.preexisting),
            plan=[{"name": c.name, "from": c.original, "to": c.value, "param_type": c.param_type} for c in p.changes])
        self._daemon: Any = None

    def _event(self, text: str) -> None:
        self.record.log.append(text)
        if self._daemon is not None:
            self._daemon.event(text, "inject")

    async def _wait_segment(self, daemon: Any, what: str) -> float:
        seg = self.spec.at.segment
        while (t := segment_event_time(daemon.runner.log, seg, what)) is None:
            await daemon.vehicle_clock.sleep(0.02)
        return t

    async def run(self, daemon: Any) -> None:
        """Inject at the scenario's moment, restore at the segment's end (cancelled when the flight ends)."""
        self._daemon = daemon
        await daemon.link_open.wait()
        rec, spec = self.record, self.spec
        self._event(f"inject: kind {spec.disturbance.kind} at segment {spec.at.segment} reached + "
                    f"{spec.at.after_reached_s:g} s; windows peak {spec.peak_window_s:g} s, steady "
                    f"{spec.steady_window_s[0]:g}-{spec.steady_window_s[1]:g} s: {rec.description}")
        self._event("inject: plan: " + (", ".join(f"{c['name']} {c['from']:g} -> {c['to']:g}" for c in rec.plan)
                                        or "nothing to change"))
        for n in rec.notes:
            self._event(n if n.startswith("inject: ") else f"inject: note: {n}")
        t_reached = await self._wait_segment(daemon, "reached")
        await daemon.vehicle_clock.sleep_until(t_reached + self.spec.at.after_reached_s)
        await self.apply(daemon.link, lambda: daemon.vehicle_time_s)
        await self._wait_segment(daemon, "done")
        await self.restore(daemon.link, "in flight", lambda: daemon.vehicle_time_s)

    async def apply(self, link: VehicleLink, now: Callable[[], float]) -> None:
        rec, p = self.record, self.prepared
        for ch in p.plan.changes:
            self.journal.before_set(ch, p.system, p.autopilot)
            try:
                got = await set_confirmed(link, ch.name, ch.value, ch.param_type)
            except InjectError as exc:
                self._event(f"inject: {exc}: NOT confirmed; the disturbance is incomplete")
                return
            if not _same(got, ch.value):
                self._event(f"inject: set {ch.name} {ch.original:g} -> {ch.value:g}: the target reads back {got:g}: "
                            "NOT confirmed; the disturbance is incomplete")
                return
            self._event(f"inject: set {ch.name} {ch.original:g} -> {got:g} (confirmed)")
        rec.confirmed = True
        rec.t_inject_s = now()
        self._event(f"{STARTED}: {p.plan.description}")

    async def restore(self, link: VehicleLink, how: str, now: Callable[[], float] | None = None) -> bool:
        """Put back what the journal holds for this flight (True: everything is back)."""
        if not self.journal.entries():
            self.record.restored = True
            return True
        failed = await put_back(link, self.journal, self._event)
        if not failed:
            self.record.restored, self.record.restored_how = True, how
            self.record.t_restore_s = now() if now is not None else None
            self._event(f"inject: every parameter back ({how})")
        return not failed


async def restore_after(injector: Injector | None, journal: Journal, url: str, timeout_s: float) -> None:
    """After the flight, however it ended: put back on a fresh connection to *url* whatever *journal* still
    holds (the in-flight restore did not happen or did not finish). Never raises: what could not be put
    back stays in the journal and is said in the injector's record."""
    if not journal.entries():  # nothing this run changed is left changed (restored in flight, or never set)
        if injector is not None:
            injector.record.restored = True
        return
    notes: list[str] = []
    say = injector.record.log.append if injector is not None else notes.append
    try:
        async with vehicle_link(url, timeout_s) as (link, _hb):
            failed = await put_back(link, journal, say)
    except (NoVehicle, OSError, ConnectionError, InjectError) as exc:
        say(f"inject: could not reach {url} to put the parameters back ({exc}); the journal {journal.path} keeps "
            "them for the next run (or: offboard hil restore --target URL)")
        return
    if injector is not None and not failed:
        injector.record.restored, injector.record.restored_how = True, "after the flight"
        say("inject: every parameter back (after the flight)")


async def restore_target(url: str, journal: Journal, timeout_s: float,
                         note: Callable[[str], None]) -> list[str]:
    """``offboard hil restore``: put back what *journal* holds on *url*; the names that could not be."""
    pending = journal.entries()
    if not pending:
        note(f"nothing to restore on {url} (no journal at {journal.path})")
        return []
    async with vehicle_link(url, timeout_s) as (link, _hb):
        return await put_back(link, journal, note)



_AT = re.compile(r"inject: kind (\w+) at segment (\d+) reached \+ ([-+.\deE]+) s; windows peak ([-+.\deE]+) s, "
                 r"steady ([-+.\deE]+)-([-+.\deE]+) s: (.*)")
_SET = re.compile(r"inject: set (\S+) \S+ -> ([-+.\deEinfa]+) \(confirmed\)")


def recorded_injection(events: list[tuple[float, str]]) -> tuple[InjectSpec, list[tuple[str, float]]] | None:
    """The injection a flight recorded (its ``inject`` events): its spec (kind, moment, windows) and the
    confirmed (name, value) sets in order; None without one."""
    spec, sets = None, []
    for _, text in events:
        if (m := _AT.match(text)) and spec is None:
            spec = InjectSpec(At(int(m.group(2)), float(m.group(3))), Disturbance(m.group(1)), float(m.group(4)),
                              (float(m.group(5)), float(m.group(6))))
        elif m := _SET.match(text):
            sets.append((m.group(1), float(m.group(2))))
    return (spec, sets) if spec is not None else None
