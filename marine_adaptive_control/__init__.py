"""marine_adaptive_control: cascaded adaptive control of ocean vehicles with actuator dynamics.

Implements Fossen & Fjellstad, "Cascaded adaptive control of ocean vehicles with significant actuator
dynamics". The numerical core (:mod:`marine_adaptive_control.core`) imports numpy only.
"""

__version__ = "0.1.0"
