"""ROS 2 nodes of marine_adaptive_control: thin translators between topics and the numpy core.

One node per module, each with a ``main(args=None)`` console-script entry point:

* :mod:`.simulator` — integrates a vehicle plant (:mod:`marine_sim.models`) and publishes its state;
* :mod:`.controller` — the sampled adaptive controller at ``sample_rate_hz``.

Topics are relative (``odom``, ``u_c``, ...), so ``--ros-args -r __ns:=/rov`` puts a vehicle's nodes
and topics under one namespace. Frames follow REP-103 (see :mod:`marine_adaptive_control.vehicles.frames`).
"""
