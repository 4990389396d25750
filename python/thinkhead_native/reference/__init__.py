"""Pure-numpy references of the C++ kernels: the oracle for tests, the baseline for benchmarks.

Each function here computes the same thing as its C++ twin, written for clarity.
"""
