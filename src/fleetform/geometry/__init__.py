"""fleetform.geometry: rigid-body math (pure, no imports from the rest of the package)."""
