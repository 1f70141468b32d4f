#!/usr/bin/env bash
# The main job with embedded defaults: simulate -> Table 1 -> reduction -> baselines (results/preprocessing),
# then identify with every algorithm and seed -> tables and figures (results/paper_study), the paper's GA with
# evolved against least-squares consequents (results/paper_ga; finished runs are kept), then the
# generalisation benchmark on robots drawn at random (results/generalisation; finished cases are kept), then
# raw logs of arms with nonlinear friction: classical fit against the fuzzy-augmented backbone (results/real_robots),
# the real Kinova Gen3 logs (results/real_robots/kinova_gen3.*), planned excitation against random paths
# (results/excitation), then tracking with the identified models' feedforward (results/control).
# ./run.sh --quick runs only the short variant of the comparison study (results/paper_study_quick).
source "$(dirname "$0")/venv.sh"
cd "$root"
quick=()
for arg in "$@"; do
    case "$arg" in
        --quick) quick=(--quick) ;;
        *) echo "usage: ./run.sh [--quick]" >&2; exit 2 ;;
    esac
done
if [ ${#quick[@]} -eq 0 ]; then
    python studies/preprocessing.py
fi
gfid-moo study studies/paper_study.toml "${quick[@]}"
if [ ${#quick[@]} -eq 0 ]; then
    python studies/paper_ga.py
    python studies/generalisation.py
    python studies/real_robots.py
    python studies/kinova_gen3.py
    python studies/excitation.py
    python studies/control.py
fi
