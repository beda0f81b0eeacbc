"""The benchmarks of sklearn_mls (not installed with the package).

A regular package, so ``python -m benchmarks`` finds this folder even when an
installed distribution ships a top-level ``benchmarks`` package.
"""
