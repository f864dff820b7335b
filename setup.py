# The compiled core needs an Extension, which setup.cfg cannot declare; everything else is in setup.cfg.
from setuptools import Extension, setup

setup(ext_modules=[Extension("fila_petsc._core", ["fila_petsc/_core.c"],
                             extra_compile_args=["-O3", "-std=c99"], libraries=["m"])])
