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
source "$(dirname "$0")/venv.sh"
cd "$root"
quick=()
fresh=()
for arg in "$@"; do
    case "$arg" in
        --quick) quick=(--quick) ;;
        --fresh) fresh=(--fresh) ;;
        *) echo "usage: ./run.sh [--quick] [--fresh]" >&2; exit 2 ;;
    esac
done
if [ ${#quick[@]} -ne 0 ]; then
    gfid-moo study studies/paper_study.toml --quick "${fresh[@]}"
    exit
fi
start=$SECONDS
steps=(preprocessing paper_study paper_ga generalisation real_robots kinova_gen3 excitation control summary)
for k in "${!steps[@]}"; do
    step=${steps[$k]}
    echo "[run.sh $((k + 1))/${#steps[@]}, $((SECONDS - start)) s] $step" >&2
    case "$step" in
        paper_study) gfid-moo study studies/paper_study.toml "${fresh[@]}" ;;
        preprocessing|summary) python "studies/$step.py" ;;
        *) python "studies/$step.py" "${fresh[@]}" ;;
    esac
done
echo "[run.sh] done in $((SECONDS - start)) s; the summary: results/README.md" >&2
