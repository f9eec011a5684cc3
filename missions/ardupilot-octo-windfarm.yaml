# An ArduPilot (ArduCopter) octocopter crossing a row of wind turbines to an inspection point,
# then landing there. Towers are vertical cylinders, nacelles boxes and rotor discs are kept clear
# with spheres around each hub. Altitudes are written AMSL, as some operators file them.
name: ardupilot-octo-windfarm
vehicle: {frame: octo, autopilot: ardupilot, cruise_speed: 9}
origin: {lat: 53.5512, lon: 7.1234, alt: 5.0}
start: {position: [0, 0, 0], heading: 90}
goal: {position: [900, 160, 30], heading: 270}
bounds: {min: [-50, -200, 0], max: [1000, 400, 200]}
clearance: 15
obstacles:
  - {type: cylinder, center: [300, 40], radius: 3, z: [0, 100]}
  - {type: sphere, center: [300, 40, 100], radius: 65}
  - {type: box, min: [292, 34, 96], max: [312, 46, 104]}
  - {type: cylinder, center: [600, 120], radius: 3, z: [0, 100]}
  - {type: sphere, center: [600, 120, 100], radius: 65}
  - {type: box, min: [592, 114, 96], max: [612, 126, 104]}
  - {type: cylinder, center: [450, -60], radius: 3, z: [0, 100]}
  - {type: sphere, center: [450, -60, 100], radius: 65}
  - {type: box, min: [442, -66, 96], max: [462, -54, 104]}
planner: {seed: 3, step: 40}
mission: {altitude_frame: amsl, takeoff_altitude: 25, end: land, path_tolerance: 3, acceptance_radius: 2}
