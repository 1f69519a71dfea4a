"""heeltoe_walk's ROS adapters: every module that imports rclpy or a message package.

* :mod:`.probe` / :mod:`.collector` -- :class:`~.probe.GraphProbe`, a test-and-walk.py node
  (graph waits, subscriptions, publishers, services, remote parameters);
* :mod:`.recorder` -- the MCAP recorder and the rclpy bag decoder;
* :mod:`.tap` -- a lean subscription loop of its own node for tick-rate topics (the recorder's,
  :meth:`~.probe.GraphProbe.latest`);
* :mod:`.graph` -- rclpy helpers of the walk (acknowledgements);
* :mod:`.walk`, :mod:`.readiness`, :mod:`.events`, :mod:`.run`, :mod:`.finish` -- one walk through
  the nodes in phases (the state the phases share, wait until ready and reset, pushes and scheduled
  inputs, the walk loop, stop + collect).
"""
