# Parameters of a ground-station deployment: the three nodes as separate processes.
#   ros2 run interval_planner interval_planner_node --ros-args \
#       --params-file install/pipeline_bringup/share/pipeline_bringup/config/ground_station.yaml
# Doubles are written as 400.0: an integer there is refused (InvalidParameterTypeException).
wind_ingest:
  ros__parameters:
    source: file
    file: /data/forecast/ens.grib2
    level_hpa: 250.0
    area: "25,75,-100,20"
    poll_period_s: 10.0
grey_quant:
  ros__parameters:
    method: grey
    c: 2.5
interval_planner:
  ros__parameters:
    tas_kt: 450.0
    fanout: 20
    dlat_deg: 0.05
    dlon_deg: 0.25
    ground_speed: triangle
    stencil_span: 4
    stencil_slope: 4
    plan_default: false
    members: true
    # The journal of standing and unanswered requests (docs/ground-station.md,
    # "Requests: the delivery contract"): they survive a planner restart.
    state_file: ~/.local/state/interval_planner/ground_station.json
    members_wait_s: 10.0
    max_members: 200
recorder:
  ros__parameters:
    output: /data/recordings/run.mcap
