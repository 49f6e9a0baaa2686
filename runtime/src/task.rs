//! Task expressions: Boolean formulas over target-region names (filled in by the sim-host work).
