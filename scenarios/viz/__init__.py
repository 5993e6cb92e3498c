"""Looking at runs: Rerun recordings (missions, flights, the visibility validation) and mission figures."""
