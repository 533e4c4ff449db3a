"""Everything that learns. Imports the environment, never the simulators."""
