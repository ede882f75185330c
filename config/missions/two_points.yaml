# Two waypoints in odom (ENU, m) with a 45 deg turn between them, then the fins off: the shortest
# waypoint run that shows arrival, a turn and the stop. No speed: the guidance's cruise speed
# (cruise_fraction x the design's model top speed, capped at its stable speed; 5.1 mm/s for a fish
# fin on the default body, top speed 8.4 mm/s), so about 7 minutes of simulated time. The
# radius, 0.15 m, is three turning radii at that speed (u / r_lim(u) = 5 cm) and a little more
# than what a 1 mm/s cross current carries the body while the drives identify (15 s).
name: two_points
description: "two waypoints, a 45 deg turn, at the cruise speed, then stop"
kind: waypoints
acceptance_radius: 0.15      # m
end: stop
waypoints:
  - [1.0, 0.0]
  - [1.75, 0.75]
