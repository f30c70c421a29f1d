"""Size caps on an ensemble, shared by the quantifier node and the planner's ``Limits``: the
defaults fit real forecasts with room to spare (ECMWF ENS has 51 members)."""

#: Members of an ensemble.
MAX_MEMBERS = 200
#: Nodes of a wind grid (lat x lon): a global 0.25 deg grid has 1.04 M.
MAX_WIND_NODES = 1_100_000
