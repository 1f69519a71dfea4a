"""heeltoe_walk: run walks through the three nodes and summarise them (``walk.py`` is its command line).

One concept per module:

* :mod:`.constants` -- the nodes, their yaml files and the timing constants (``SETTLE_S``, ...);
* :mod:`.arguments` -- the parsers of the command-line values (``--push``, ``--cmd-vel``, ``--goal``, ...);
* :mod:`.parameters` -- yaml loading, declared names, the couplings walk.py keeps, the walk's length;
* :mod:`.state` -- one walk's state shared by its phases, :class:`~.state.WalkResult`;
* :mod:`.run` -- one walk in phases: start nodes, (:mod:`.readiness`) wait until ready and reset,
  (:mod:`.events`) pushes and scheduled inputs, the walk loop, stop + collect;
* :mod:`.progress` -- the progress line;
* :mod:`.summary` -- ``summary.json``, the report and the GIF;
* :mod:`.session` -- a whole walk.py session: run directory, domain, main and comparison walks
  (:func:`.session.run_session`).

:mod:`.run`, :mod:`.readiness`, :mod:`.events` and :mod:`.state` talk to the graph (through the
harness's ``GraphProbe`` and the message packages, imported once the session has set the DDS
environment); :mod:`.graph` is the one module that imports rclpy itself.
"""
