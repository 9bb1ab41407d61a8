"""The experiment kinds, one module each; every module lists its kinds in a module-level ``KINDS`` tuple
(``bench.experiments.catalog`` collects them)."""
