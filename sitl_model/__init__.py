"""Built-in SITL vehicle: multirotor physics, mixer and (later) MAVLink autopilot emulation."""
