"""robosuite task classes (one per file); importing a module registers its class with robosuite."""
