# Three waypoints in odom (ENU, m): a right-angled triangle of 1.5 m legs from the origin (the
# vehicle starts at the origin facing east), then the fins off at the last point (the start).
# No speed and no radius, so the mission scales with the fins it flies: the guidance's cruise
# speed (cruise_fraction x the design's model top speed, at most its stable speed: 5.1 mm/s for a
# fish fin on the default body, whose top speed is 8.4 mm/s with the pitch proportional to the
# flap) and its default acceptance radius, the larger of the turning radius u / r_lim(u) (5 cm
# there) and 4 u / k_psi (19 cm: the line of sight's path loop a factor four below the heading
# loop; docs/guidance.md). The legs are some eight radii and about five minutes long; the 135 deg
# corner is the hard part (the Munk moment of the turn's sway needs the fins' counter-moment).
# `end: stop`: the fins off after the last point.
name: triangle
description: "three waypoints, 1.5 m legs with 90 and 135 deg turns, at the cruise speed, then stop"
kind: waypoints
end: stop                    # fins off after the last point
waypoints:
  - [1.5, 0.0]
  - [1.5, 1.5]
  - [0.0, 0.0]
