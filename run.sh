#!/usr/bin/env bash
# The main job with embedded defaults: simulate -> Table 1 -> reduction -> baselines, into results/.
source "$(dirname "$0")/venv.sh"
cd "$root"
exec python studies/preprocessing.py "$@"
