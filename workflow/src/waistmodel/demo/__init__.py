"""SIMULATED data for demonstrations and tests: nothing here was measured."""
