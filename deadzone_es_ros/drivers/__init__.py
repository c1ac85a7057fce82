"""Plant drivers beyond the simulated WHEEL model (see docs/robot.md): examples a robot owner copies."""
