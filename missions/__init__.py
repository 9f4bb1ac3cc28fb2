"""Planned routes become waypoint missions, exported as QGC .plan, QGC WPL 110 and GeoJSON."""
