"""Wrapper: the benchmark is rollwalk.benchmarks.wbc (installed with the package); run with --quick."""

from rollwalk.benchmarks.wbc import main

if __name__ == "__main__":
    main()
