"""Wrapper: the benchmark is rollwalk.benchmarks.estimation (installed with the package); run with --quick."""

from rollwalk.benchmarks.estimation import main

if __name__ == "__main__":
    main()
