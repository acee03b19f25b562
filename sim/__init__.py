"""The simulated world: genome, phenotype, controller, envelope, MuJoCo world, evolution."""
