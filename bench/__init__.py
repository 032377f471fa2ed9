"""The benchmarks (`make bench` = `python -m bench.run`); never part of the test suite.

simulate.py (frames/s against the physics-only and render-only limits), train.py (PAM training
samples/s side by side with the plain model, and test MCC of both on the quick data),
streaming.py (StreamingPAM ms per frame), e2e.py (a finished run's benchmarks/*.tsv).
Results: bench/results/*.json (ignored by git), summarised in docs/performance.md.
"""
