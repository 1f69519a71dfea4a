"""heeltoe_walk: run walks through the three nodes, record and analyse them (``walk.py`` is its
command line).

One concept per module.  The ROS-free core:

* :mod:`.constants` -- the nodes, their yaml files and the timing constants (``SETTLE_S``, ...);
* :mod:`.arguments` -- the parsers of the command-line values (``--push``, ``--cmd-vel``, ``--goal``, ...);
* :mod:`.parameters` -- yaml loading, declared names, the couplings walk.py keeps, the walk's length;
* :mod:`.state` -- one walk's result (:class:`~.state.WalkResult`) and failure;
* :mod:`.processes` -- the node processes (:class:`~.processes.ProcessGroup`);
* :mod:`.progress` -- the progress line;
* :mod:`.summary` -- ``summary.json``, the report and the GIF;
* :mod:`.session` -- a whole walk.py session: run directory, domain, main and comparison walks
  (:func:`.session.run_session`);
* :mod:`.bag` -- MCAP bags in ROS 2 CDR; :mod:`.metrics`, :mod:`.report`, :mod:`.render` -- the
  run metrics, the HTML report, the GIF; :mod:`.path_tracking`, :mod:`.walk_segments`,
  :mod:`.push_map`, :mod:`.bad_commands` -- the online walks' and the benches' analysis and inputs.

:mod:`.ros` holds every module that imports rclpy or a message package: the graph probe, the
recorder, and one walk in phases (:mod:`.ros.run`: start nodes, (:mod:`.ros.readiness`) wait until
ready and reset, (:mod:`.ros.events`) pushes and scheduled inputs, the walk loop, stop + collect),
imported once the session has set the DDS environment.
"""
