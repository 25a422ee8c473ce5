"""The simulator: the one propagator (chief + deputies, finite burns) and the sim node shell."""
