stream: { rate_hz: 5000 }
drones: 3
formation: { shape: hexagon }
