"""Wrapper: the benchmark is rollwalk.benchmarks.planning (installed with the package); run with --quick."""

from rollwalk.benchmarks.planning import main

if __name__ == "__main__":
    main()
