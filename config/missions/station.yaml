# Keep station at a point 1 m east of the start. Holding a point with forward thrust only means
# facing into the current and swimming at its speed through the water, so it needs a current the
# fins can swim against with a margin for steering: for a fish fin on the default body (top speed
# 8.4 mm/s with the pitch proportional to the flap) up to about half the top speed, e.g.
# `fin_sim --current=-0.004,0` (4 mm/s from ahead, i.e. flowing west). In still water the vehicle
# stops at the floor amplitude's tiny thrust, coasting u tau_u (~20 cm from the cruise speed) past
# the point and coming back.
name: station
description: "go to (1, 0) and keep station there (against a current)"
kind: hold
acceptance_radius: 0.2       # m
point: [1.0, 0.0]
