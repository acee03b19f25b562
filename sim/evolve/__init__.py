"""Co-evolution of predator and prey: GA, run store, executors (no MuJoCo import here)."""
