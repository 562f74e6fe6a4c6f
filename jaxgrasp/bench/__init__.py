"""Benchmarks behind ``jaxgrasp bench``: each measures jaxgrasp against anchor libraries in the
same run on the same device, prints a table and writes JSON. (They live in the package, not in
experiments/, so that the installed ``jaxgrasp`` command can run them.)"""
