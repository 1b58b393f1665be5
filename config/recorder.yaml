# recorder node (fo_control_ros/nodes/recorder.py): rosbag2-compatible MCAP bags.
# Defaults shown; `fo-control up --record DIR` and launch/sim.launch.py set `output`.
/**/recorder:
  ros__parameters:
    output: ""                 # bag directory to create (NAME/NAME_0.mcap + metadata.yaml); "" = ./fo_bag_<UTC time>
    regex: ""                  # record every topic matching this; "" = the vehicle's: ^<ns>/fo/ and /diagnostics
    # topics: ["/fo/attitude", "/fo/torque_cmd"]   # explicit list instead of the regex
    chunk_size: 262144         # bytes per zstd chunk; after SIGKILL at most the open chunk is lost
    compression: zstd          # zstd | lz4 | none
    chunk_interval: 1.0        # s: a chunk is also closed when it is this old (slow topics reach the disk)
    discovery_period: 0.2      # s (steady clock): how often the ROS graph is checked for new topics
    batch_period: 0.005        # s: pause after a wake-up so the next one takes a batch (fewer wake-ups)
    queue_depth: 10000         # subscription history depth: what may queue up while the recorder is busy
