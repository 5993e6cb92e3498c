"""A planned scan as a MAVLink mission: export as QGC WPL, dry-runs against a simulated or external vehicle."""
