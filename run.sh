#!/usr/bin/env bash
# The main job with embedded defaults: simulate -> Table 1 -> reduction -> baselines (results/preprocessing),
# then identify with every algorithm and seed -> tables and figures (results/paper_study), the paper's GA with
# evolved against least-squares consequents (results/paper_ga; finished runs are kept), then the
# generalisation benchmark on robots drawn at random (results/generalisation; finished cases are kept), then
# raw logs of arms with nonlinear friction: classical fit against the fuzzy-augmented backbone (results/real_robots),
# the real Kinova Gen3 logs (results/real_robots/kinova_gen3.*), planned excitation against random paths
# (results/excitation), then tracking with the identified models' feedforward (results/control).
# Every study keeps its finished runs (results/*/runs) and reuses them while their settings, inputs and the
# package's code are unchanged; ./run.sh --fresh makes them all again. Last, results/README.md is generated.
# ./run.sh --quick runs only the short variant of the comparison study (results/paper_study_quick).
# studies/main_job.py runs the steps under one progress bar and prints each step's lines above it.
source "$(dirname "$0")/venv.sh"
cd "$root"
exec python studies/main_job.py "$@"
