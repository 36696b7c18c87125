"""The command-line tools (``ros2 run marine_adaptive_control <tool>``), each a module with ``main(argv)``.

* :mod:`.reproduce`: the offline run of an example (no ROS) — summary and figures;
* :mod:`.run_examples`: the main job — the paper examples as separate ROS 2 processes over DDS.

The ROS nodes (``simulator``, ``controller``, ``reference_publisher``, ``recorder``, ``replay``,
``recover``) live in :mod:`marine_adaptive_control.ros.nodes`; ``setup.py`` maps every executable name to its
``module:main``.
"""
