"""Foreign test FMUs (C and pythonfmu) for the master's tests; see docs/foreign_fmus.md."""
