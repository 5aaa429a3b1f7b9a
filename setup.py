"""Build of the compiled step kernel (everything else is in pyproject.toml).

``pip install .`` compiles ``rotor_model/_kernel.c`` into the extension module ``rotor_model._kernel`` (a C
compiler is a build requirement). In a source checkout: ``python setup.py build_ext --inplace``.
"""
from setuptools import Extension, setup

setup(ext_modules=[Extension("rotor_model._kernel", sources=["rotor_model/_kernel.c"],
                             depends=["rotor_model/_kernel.h", "rotor_model/_kernel_coeffs.h"],
                             include_dirs=["rotor_model"], define_macros=[("RK_PYTHON_EXTENSION", "1")],
                             extra_compile_args=["-std=gnu99", "-O3", "-funroll-loops"])])
