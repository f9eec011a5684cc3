# Lab samples from a clinic 1 km south-west of Rigshospitalet, Copenhagen, to a drone pad by
# the hospital (ArduCopter quad). The straight route crosses two no-fly zones: the hospital's
# helicopter pad (a circle, its centre given in lat/lon) and a school yard (a polygon, local
# metres). Both are zones of unlimited height: the planner keeps the 10 m clearance from them
# and the .plan carries them as exclusion fences, with an inclusion fence 10 m outside the
# flight volume and two rally points (a park, an open car park) for a return that cannot go
# home. Positions are illustrative, not surveyed.
name: hospital-nofly
vehicle: {frame: quad, autopilot: ardupilot, cruise_speed: 10}
origin: {lat: 55.6916, lon: 12.5532, alt: 14.0}
start: {position: [0, 0, 0]}
goal: {position: [900, 500, 0], heading: 60}
bounds: {min: [-100, -150, 0], max: [1000, 700, 120]}   # a 120 m ceiling
clearance: 10
obstacles:
  - {type: box, name: ward block, min: [760, 560, 0], max: [880, 640, 45]}
  - {type: box, name: car park deck, min: [120, -120, 0], max: [200, -60, 14]}
no_fly:
  - {type: circle, name: helipad, center: {lat: 55.694842, lon: 12.5635366}, radius: 90}
  - {type: polygon, name: school, polygon: [[240, 110], [370, 110], [370, 230], [240, 230]]}
geofence: {inclusion: bounds, margin: 10}
rally:
  - {position: [80, 320, 30]}     # a park north of the route
  - {position: [800, 150, 30]}    # an open car park south of the hospital
planner: {seed: 1, step: 40}
mission: {takeoff_altitude: 20, end: land, path_tolerance: 3}
