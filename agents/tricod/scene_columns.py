"""The columns of a scene (one entry per entity), as the twin world holds them and world states carry them.

Kept apart from ``agents.tricod.twin`` so that reading a message's schema needs neither numba nor the simulator.
"""

FIELDS_F = ("x", "y", "heading", "speed", "length", "width", "a", "b", "t_wanted", "s0", "delta", "politeness",
            "lc_gain", "lc_max_brake", "acc_max", "target_speed", "timer", "brake_decel", "accel0")
FIELDS_I = ("vid", "kind", "lane", "target_lane", "cav_index")
FIELDS_B = ("crashed", "lc_enabled")
KINDS = ("hdv", "cav", "static", "broken")  # the values of ``kind`` (agents.tricod.twin_kernel.KIND_*)
