"""hcs-tracer: tracer diffusion in a freely cooling granular gas (HCS).

Import packages: ``theory`` (closed forms of the paper), ``analysis`` (the
shared reduction of tracer collision events), ``dsmc`` and ``edmd`` (the two
simulators), and this one (command line, replica runner, result files).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("hcs-tracer")
except PackageNotFoundError:  # running from a source tree without install
    __version__ = "0+unknown"
