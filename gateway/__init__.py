"""Sans-IO MAVLink protocols (missions, parameters, start) and their drivers: upload, verify, clear and start a fleet."""
