# The operator's console in the browser (`svip console`, svip.console; the node's own
# parameters are config/nodes/console.yaml).
host: 127.0.0.1            # the page is served on this address only (a local port)
port: 8080
# Cloud points sent to the page per frame: more are thinned evenly (a browser draws some ten
# thousand points smoothly; the perceived cloud has up to about 30000).
max_points: 12000
point_size_m: 0.006
# How often the page is redrawn from the graph's topics, at most (s): the arms follow every
# joint state up to this rate, the cloud and boxes each camera frame up to theirs.
arms_period_s: 0.05
cloud_period_s: 0.3
# Label colours of the clouds (RGB hex), by the label names of docs/interfaces.md (the cell
# parts and config/objects.yaml's objects); a label without one is drawn grey.
label_colours:
  table: "#9a9a9a"
  robot: "#5f6b7a"
  gripper_left: "#2f80ed"
  gripper_right: "#f2994a"
  peg: "#e02424"
  socket: "#1c64f2"
  pole: "#9b51e0"
  bin: "#27ae60"
  cube: "#e3a008"
other_colour: "#808080"
# The planned paths of the gripper centres (each arm its colour), the perceived object boxes.
path_colours: {left: "#2f80ed", right: "#f2994a"}
box_colour: "#31c48d"
# Stop: after the running plan is cancelled, the arms are held where they are by a short
# trajectory per arm from the bridge's command onto the measured joints (the bridge refuses a
# hold that starts off its newer command, as it does while a trajectory still runs on; it is
# made again from the next command heard).
stop:
  result_timeout_s: 20.0   # wait this long for the cancelled plan to end
  quiet_s: 0.2             # a policy's action stream counts as stopped after this silence
  hold_speed: 0.5          # fraction of the joint velocity limits for the hold
  hold_attempts: 20
  hold_timeout_s: 10.0     # each hold's wait for the bridge to apply it (or the next command)
