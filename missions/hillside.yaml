# An ArduCopter quad surveys a mast on a hillside west of Lisbon: it takes off from a field at
# the foot of the slope, flies up the ridge past a radio mast and lands near the top. The ground is a DEM (terrain: hillside-dem.tif, made
# by tools/make_hillside_dem.py): the planner keeps the clearance from it as from the mast,
# start and goal are given as heights above the ground (agl), the origin's altitude is the
# ground's, and no point of the route is more than 120 m above the ground under it.
name: hillside
vehicle: {frame: quad, autopilot: ardupilot}
origin: {lat: 38.7160, lon: -9.1850}
terrain: {file: hillside-dem.tif}
start: {position: [0, 0], agl: 0}
goal: {position: [620, 540], agl: 0, heading: 45}
bounds: {min: [-150, -150, -20], max: [900, 750, 230]}
clearance: 12
ceiling_agl: 120
obstacles:
  - {type: cylinder, name: radio mast, center: [300, 262], radius: 4, z: [40, 150]}
planner: {seed: 4}
mission: {takeoff_altitude: 15, end: land}
