"""Numerical back ends shared by the stages: C code generation and its cache
(:mod:`.codegen`), per-tick CasADi Functions through ``Function.buffer()``
or compiled C (:mod:`.buffered`), and SX expressions turned into vectorised numpy source
(:mod:`.numpy_source`)."""
