"""The flight model: how long a route takes and how much energy it needs, as fuzzy numbers.

Holds the aircraft types (``aircraft``), the multirotor power model (``power``), leg by leg fuzzy
time and energy (``model``), the same on the searches' arrays for many routes at once, and the
energy-optimal routes (``table``), the scenario's flight fields (``fields``) and what gives every
planned route its flight and applies the battery threshold (``annotate``), and a crisp model of
what ArduCopter's AUTO mode flies, from its firmware (``autopilot``: S-curve legs, corner blending,
takeoff, landing and land detector) and of what PX4's flies (``px4``: its trajectory generator, the
navigator's acceptance, takeoff ramp and landing slowdown, its loop compiled in ``_px4_kernel``), with the plan's times from them
(``flown``, ``flown_px4``, their shared ``mission_base``; parameter sets: ``parameters``; what a
vehicle must hold for those times: ``vehicle``). It may import the airspace (for the legs), the searches
(for the arrays) and the shared modules.
"""
