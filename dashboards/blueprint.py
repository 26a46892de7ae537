"""The default Rerun layout written into every recording."""

from __future__ import annotations

import rerun.blueprint as rrb


def default_blueprint(n_cavs: int = 3) -> rrb.Blueprint:
    series = [rrb.TimeSeriesView(origin="/cav", name="CAV speed [m/s]",
                                 contents=[f"/cav/{i}/speed" for i in range(n_cavs)]),
              rrb.TimeSeriesView(origin="/cav", name="CAV gap [m]", contents=[f"/cav/{i}/gap" for i in range(n_cavs)]),
              rrb.TimeSeriesView(origin="/cav", name="TTC [s] / DRAC [m/s^2]",
                                 contents=[f"/cav/{i}/ttc" for i in range(n_cavs)] +
                                          [f"/cav/{i}/drac" for i in range(n_cavs)]),
              rrb.TimeSeriesView(origin="/coord", name="mode (1 = LQR, 2 = DRL) / decision ms",
                                 contents=["/coord/mode", "/coord/decision_ms"])]
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Spatial2DView(origin="/world", name="top view",
                              contents=["/world/lanes", "/world/vehicles", "/world/twin/**"]),
            rrb.Horizontal(*series),
            rrb.Horizontal(rrb.TextLogView(origin="/coord/events", name="coordinator events"),
                           rrb.TextLogView(origin="/world/summary", name="episode summary")),
            row_shares=[3, 2, 1.2],
        ),
        collapse_panels=True,
    )
