"""hcs-tracer: tracer diffusion in a freely cooling granular gas (HCS).

Import packages: ``theory`` (closed forms of the paper), ``analysis`` (the
shared reduction of tracer collision events), ``dsmc`` and ``edmd`` (the two
simulators), and this one (command line, replica runner, result files).
"""


def __getattr__(name):
    # __version__ on first use: importing analysis (Numba) is not needed to import this package
    if name == "__version__":
        from analysis.files import package_version

        return package_version()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
