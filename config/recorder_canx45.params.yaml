# formation-recorder recording every topic of the CanX-4&5 scenarios' table to one bag:
#   formation-recorder --ros-args --params-file config/recorder_canx45.params.yaml
# Every parameter is listed in docs/parameters.md.
formation_recorder:
  ros__parameters:
    bag: flight_canx45               # output bag folder (must not exist); "": bags/flight_<time>
    scenario: canx45_ato1000_ato500  # sets chief and deputies; or chief/deputies below
    chief: chief
    deputies: [deputy1]
    # topics: [/clock, /chief/state, /deputy1/state]   # a subset of the table; absent: all
    compression: zstd                # zstd | none
    all_topics: false                # also record every topic discovered on the graph ...
    discovery_period_s: 1.0          # ... looked for every this many wall s
    exclude: [/rosout, /parameter_events]
    managed: false                   # true: wait unconfigured for lifecycle transitions
