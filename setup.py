"""Build of redres's compiled kernels (Cython extensions, compiled at install); the rest is in pyproject.toml."""

from Cython.Build import cythonize
from setuptools import Extension, setup

KERNELS = ["redres.model.map_kernels", "redres.model.tree_kernels", "redres.model.closure_kernels",
           "redres.smoothing.band_kernels", "redres.costs.cost_kernels",
           "redres.costs.distance_kernels"]

setup(ext_modules=cythonize([Extension(name, [name.replace(".", "/") + ".pyx"], extra_compile_args=["-O3"])
                             for name in KERNELS]))
