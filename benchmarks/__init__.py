"""Vind's benchmarks: each ``bench_<name>.py`` measures Vind side by side with the library a
user would pick instead, in the same run, and reports ratios. Run all with ``make bench``
(``python -m benchmarks``) or one with ``python benchmarks/bench_<name>.py``."""
