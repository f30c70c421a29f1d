# Parameters of the demo deployment (make demo reads this file): the paper's case on the
# built-in synthetic ensemble, in time (5 valid times 3 h apart: its jet drifts east and
# strengthens), with every member planned as the probability-method baseline.
wind_ingest:
  ros__parameters:
    source: synthetic
    synthetic_seed: 2016
    synthetic_members: 34
    synthetic_steps: 5
    synthetic_step_h: 3.0
grey_quant:
  ros__parameters:
    method: grey
    c: 2.5
interval_planner:
  ros__parameters:
    tas_kt: 400.0
    fanout: 20
    dlat_deg: 0.05
    dlon_deg: 0.25
    ground_speed: paper
    default_origin_deg: [30.0, -90.0]
    default_destination_deg: [60.0, 10.0]
    plan_default: true
    members: true
    # The journal of standing and unanswered requests (docs/ground-station.md,
    # "Requests: the delivery contract"): they survive a planner restart.
    state_file: ~/.local/state/interval_planner/demo.json
