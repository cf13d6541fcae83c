"""Everything that runs inside an FMU: the pure model (``fmus.model``), the pythonfmu base of the
project's slaves (``fmus.slave_base``) and one slave per block (``fmus/<block>/``).

Nothing here imports the master (``orchestrator``).  ``drifters build`` copies this package,
renamed per block (``drifters_<block>_core``), into each FMU, so the slaves' relative imports
resolve the same way in the source tree and inside a built FMU, and two FMUs in one process never
share a module.
"""
