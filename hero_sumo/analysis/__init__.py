"""Read-only over run directories: rliable statistics, tables, plots, the results report."""
