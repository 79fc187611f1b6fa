"""Every speed measurement of the project, in one place: ``offboard bench`` runs them all and writes
``bench.json`` (:mod:`offboard.bench.cli`); each module also runs its section alone.

Sections of ``bench.json`` (``results`` keys are ``section.name_unit``) and the module behind each:

* ``controller`` / ``ndo``: one step of the control law (robust, paper, PID; torque and rate output)
  and of the disturbance observer, µs (median over repetitions, ``time.perf_counter``);
  :mod:`offboard.bench.law`;
* ``paper_sim``: the 30 s paper scenario at 1 kHz (:func:`offboard.simulate.simulate`), wall time;
  :mod:`offboard.bench.law`;
* ``physics``: one 6-DOF step of the mock (:mod:`offboard.bench.physics`), µs;
* ``mock_lockstep``: the mock in lockstep alone / with a trivial controller over UDP / free-running
  (:mod:`offboard.bench.mock`), as multiples of real time;
* ``daemon_lockstep_<R>hz``: the daemon (the NDO-SBC law) flying ``hover-3m`` against the in-process
  mock in lockstep (``offboard demo``'s code path): the closed loop's real-time factor;
* ``timer_baseline_<R>hz``: an empty asyncio loop on the daemon's schedule: the lateness the machine
  itself adds (timer wake-ups, other processes), to read the daemon's lateness against
  (:mod:`offboard.bench.daemon`);
* ``daemon_realtime_<R>hz`` and ``daemon_flood_<R>hz``: the daemon at R Hz on the wall clock against
  ``sitl-mock --speedup 1`` in a subprocess, without and with a junk flooder process
  (:mod:`offboard.bench.daemon`, :mod:`offboard.bench.flood`): loop rate, jitter, telemetry→setpoint
  latency, setpoint lateness and late setpoints, CPU, drop counters (skipped with ``--no-realtime``);
* ``mock_realtime_clients_<R>hz``: ``sitl-mock --speedup 1`` with 1 and with 4 UDP peers, ATTITUDE
  at R Hz: worst peer's rate, arrival-interval p50 / p99 / max, simulated / wall time, missed samples
  (:mod:`offboard.bench.clients`; skipped with ``--no-realtime``);
* ``replay``: replay throughput of a 250 Hz recording (:mod:`offboard.bench.replay`);
* ``memory``: peak resident set size of the bench process (``ru_maxrss``; everything in-process: the
  law, the simulations, the daemon, the replays), its peak after each section, and the peaks of the
  ``sitl-mock`` and flooder subprocesses (``VmHWM`` from ``/proc``: a child's ``ru_maxrss`` would
  include the copy of the bench process it was forked as).

This package imports nothing itself: the flooder runs as ``python -m offboard.bench.flood`` in its own
process, and its peak memory is measured, so importing the package must not load the rest.

Numbers describe the machine they ran on (``machine`` in bench.json); they belong in
``docs/benchmarks.md`` with the machine named, never in a pass/fail test.
"""
