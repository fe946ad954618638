"""Wrapper: the benchmark is rollwalk.benchmarks.peer_upkie (installed with the package)."""

from rollwalk.benchmarks.peer_upkie import main

if __name__ == "__main__":
    main()
