# Two waypoints in odom (ENU, m) with a 45 deg turn between them, then the fins off: the shortest
# waypoint run that shows arrival, a turn and the stop. No speed and no radius: the guidance's
# cruise speed (cruise_fraction x the design's model top speed, at most its stable speed;
# 5.1 mm/s for a fish fin on the default body, top speed 8.4 mm/s) and its default acceptance
# radius (the larger of the turning radius and 4 u / k_psi: 19 cm there), so about 7 minutes of
# simulated time for the 1 m and 1.06 m legs.
name: two_points
description: "two waypoints, a 45 deg turn, at the cruise speed, then stop"
kind: waypoints
end: stop
waypoints:
  - [1.0, 0.0]
  - [1.75, 0.75]
