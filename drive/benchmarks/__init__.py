"""Speed benchmarks behind ``drive-bench``: timing helpers, the measured sections, and running each section in
a fresh process so that its peak memory is its own."""
