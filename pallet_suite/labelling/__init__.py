"""Physics labelling: feasibility maps from the stability oracle, a parallel farm, datasets, validation."""
