"""Model code of the CubeSat magnetic-attitude-control FMUs.

Every module inside ``fmus`` uses *relative* imports only, so that the FMU build
can vendor a subset of the package into an FMU under a unique package name
(pythonfmu FMUs loaded in one process share one interpreter and import by module
name; see docs/architecture.md).
"""
